// posegen benchmarks: one training iteration (batch 128, 60 frames) in fp32 and bf16, and
// sampling 3000 sequences of 60 frames, for each variant; peak memory is reported as a
// counter (max RSS of the process so far, in MiB); FK over a worker's batch; and, for the roofline, the
// machine's matrix-multiply rate at the step's shapes, through libtorch (OpenBLAS's AVX2 kernels
// here) and through posegen's inference GEMM (oneDNN's AVX-512 sgemm); and, with ../shared, one
// full evaluation row (20 x 3000, matched, with fid_gcn) of the bundled model.
//
//   build/bench/posegen_bench [--benchmark_filter=...] [--skip-reference]   (threads: POSEGEN_THREADS, default all)
//   build/bench/posegen_bench --profile-step=PRESET[:PRECISION][:shapes]   (a step's time by op, at 1 thread)
// POSEGEN_BENCH_FEED_PROBABILITY overrides the training mix of fed-back batches (0.6) in the train_iteration rows.
// It first prints the a2m step (fp32 and bf16) against the PyTorch-eager reference, side by
// side (both keeping freed memory, see retain_freed_memory()), unless --skip-reference. scripts/dev/benchmark-table.sh runs
// it at 1 and 2 threads, adds two worker processes, and writes the README's table.
#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <torch/csrc/autograd/profiler_legacy.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <thread>

#include "data/humanact12.h"
#include "evaluation/evaluate.h"
#include "models/dense.h"
#include "models/generator.h"
#include "skeleton/kinematics.h"
#include "training/generator_training.h"
#include "util/files.h"
#include "util/threads.h"

using namespace posegen;

namespace {

double peak_rss_mib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}

// Real HumanAct12 when ../shared is there; otherwise random clips of the same shape.
const MotionDataset& bench_dataset() {
  static const MotionDataset dataset = [] {
    const std::string shared = shared_dir();
    if (!shared.empty()) return load_humanact12(shared + "/data/HumanAct12");
    MotionDataset synthetic;
    synthetic.skeleton = humanact12_skeleton();
    torch::manual_seed(0);
    for (int i = 0; i < 64; ++i) {
      Clip clip;
      clip.info.coarse_label = i % 12;
      clip.joints = torch::randn({80, 24, 3}, torch::kFloat64) * 0.3;
      synthetic.clips.push_back(clip);
    }
    return synthetic;
  }();
  return dataset;
}

// fused: false times the step on the plain libtorch route the fused passes replace (GRU gates,
// LayerNorm + LeakyReLU, per-frame weight-gradient adds; FusedPassesScope).
void BM_TrainIteration(benchmark::State& state, const std::string& preset, const std::string& precision,
                       bool fused) {
  FusedPassesScope passes(fused);
  TrainConfig train;
  train.precision = precision;
  // POSEGEN_BENCH_FEED_PROBABILITY=0 or 1 times teacher-forced or fed-back steps only (the
  // first is GEMM-bound; the second, a loop of small per-frame ops).
  if (const char* feed = std::getenv("POSEGEN_BENCH_FEED_PROBABILITY")) train.feed_predictions_probability = std::atof(feed);
  GeneratorTrainingTask task(model_preset(preset), train, bench_dataset(), torch::kCPU);
  for (auto _ : state) task.train_step();
  state.counters["peak_rss_MiB"] = peak_rss_mib();
}

void BM_Sample3000(benchmark::State& state, const std::string& preset) {
  torch::manual_seed(0);
  MotionGenerator model(model_preset(preset), humanact12_skeleton());
  model->eval();
  torch::NoGradGuard no_grad;
  auto labels = torch::arange(3000, torch::kLong) % 12;
  auto rng = at::detail::createCPUGenerator(0);
  for (auto _ : state) {
    auto noise = draw_sample_noise(3000, 60, 30, rng);
    benchmark::DoNotOptimize(model->sample(labels, noise));
  }
  state.counters["peak_rss_MiB"] = peak_rss_mib();
}

// One GRU layer, 60 frames x batch 128 x H 128, forward and backward from precomputed input
// gates: the recurrence every variant runs, with the fused gate pass or libtorch's ops.
void BM_GRULayer(benchmark::State& state, bool fused_gates) {
  FusedPassesScope gates(fused_gates);
  torch::manual_seed(0);
  const double bound = 1.0 / std::sqrt(128.0);
  auto input_gates = torch::randn({60, 128, 384}).requires_grad_(true);
  auto initial = torch::zeros({128, 128}).requires_grad_(true);
  auto weight = torch::empty({384, 128}).uniform_(-bound, bound).requires_grad_(true);
  auto bias = torch::empty({384}).uniform_(-bound, bound).requires_grad_(true);
  const auto upstream = torch::randn({60, 128, 128});
  for (auto _ : state) {
    auto states = gru_layer_from_gates(input_gates, initial, weight, bias);
    benchmark::DoNotOptimize(torch::autograd::grad({states}, {input_gates, initial, weight, bias}, {upstream}));
  }
}

// FK forward and backward over one worker's batch (64 clips x 60 frames of HumanAct12's 24
// joints), the skeleton pass every training step ends with.
void BM_ForwardKinematics(benchmark::State& state) {
  torch::manual_seed(0);
  const Skeleton& skeleton = humanact12_skeleton();
  auto pose = (torch::randn({64, 60, 24, 3}) * 0.8).requires_grad_(true);
  const auto lengths = torch::rand({64, 1, 24}) * 0.3 + 0.05;
  const auto upstream = torch::randn({64, 60, 24, 3});
  for (auto _ : state) {
    auto joints = forward_kinematics(skeleton, pose, lengths);
    benchmark::DoNotOptimize(torch::autograd::grad({joints}, {pose}, {upstream}));
  }
}

// The machine's float32 matrix-multiply rate through libtorch's BLAS, at the
// shapes the training step is made of: what bounds any implementation's step.
void BM_Gemm(benchmark::State& state) {
  const int64_t m = state.range(0), k = state.range(1), n = state.range(2);
  torch::manual_seed(0);
  auto a = torch::randn({m, k}), b = torch::randn({k, n}), c = torch::empty({m, n});
  for (auto _ : state) {
    torch::mm_out(c, a, b);
    benchmark::DoNotOptimize(c.data_ptr<float>());
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * m * k * n * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

// The same products through dense_addmm, the route sampling and evaluation take.
void BM_DenseGemm(benchmark::State& state) {
  const int64_t m = state.range(0), k = state.range(1), n = state.range(2);
  torch::manual_seed(0);
  torch::NoGradGuard no_grad;
  auto a = torch::randn({m, k}), b = torch::randn({k, n}), bias = torch::zeros({n});
  for (auto _ : state) benchmark::DoNotOptimize(dense_addmm(bias, a, b).data_ptr<float>());
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * m * k * n * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

// One row of the ablation table as `posegen evaluate` makes it: the bundled paper's model
// (models/proposed; its GCN decoder samples slower than a2m's), 20 x 3000, matched protocol, the
// published classifier and the GCN recognizer's fid_gcn.
void BM_EvaluateRow(benchmark::State& state) {
  const std::string shared = shared_dir();
  if (shared.empty()) {
    state.SkipWithError("../shared not found (set POSEGEN_SHARED)");
    return;
  }
  EvaluationSources sources;
  sources.model_dir = std::string(POSEGEN_SOURCE_DIR) + "/models/proposed";
  sources.recognizer_dir = std::string(POSEGEN_SOURCE_DIR) + "/models/recognizer/humanact12_coarse_all_subjects";
  sources.data_dir = shared + "/data/HumanAct12";
  sources.classifier = shared + "/models/action2motion/action_recognition_model_humanact12.tar";
  for (auto _ : state) benchmark::DoNotOptimize(evaluate(sources, EvaluationConfig()).metrics.size());
  state.counters["peak_rss_MiB"] = peak_rss_mib();
}

// Times the C++ a2m training step and the PyTorch-eager reference
// (bench/reference_a2m.py, Debian's python3-torch) at the same thread count,
// in this one invocation, and prints both and their ratio.
void compare_with_reference(int threads, int iterations) {
  // The reference runs with the same malloc settings as retain_freed_memory(), so the ratio
  // compares the implementations, not the allocators.
  const std::string command = "MALLOC_MMAP_MAX_=0 MALLOC_TRIM_THRESHOLD_=2147483647 /usr/bin/python3 " + std::string(POSEGEN_SOURCE_DIR) + "/bench/reference_a2m.py --threads " +
                              std::to_string(threads) + " --iters " + std::to_string(iterations) + " 2>&1";
  double reference = 0;
  if (FILE* pipe = popen(command.c_str(), "r")) {
    char line[512];
    while (std::fgets(line, sizeof line, pipe))
      if (const char* found = std::strstr(line, "seconds_per_iteration=")) reference = std::atof(found + 22);
    pclose(pipe);
  }
  for (const std::string precision : {"fp32", "bf16"}) {
    TrainConfig train;
    train.precision = precision;
    GeneratorTrainingTask task(model_preset("a2m"), train, bench_dataset(), torch::kCPU);
    auto step = [&] { task.train_step(); };
    step();
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < iterations; ++i) step();
    const double cpp = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / iterations;
    std::printf("a2m training step (batch 128, 60 frames, %d thread%s, %s): C++ %.4f s", threads,
                threads == 1 ? "" : "s", precision.c_str(), cpp);
    if (reference > 0) {
      std::printf(", PyTorch eager reference %.4f s, speed-up %.2fx\n", reference, reference / cpp);
    } else {
      std::printf(", PyTorch reference unavailable (needs /usr/bin/python3 with torch)\n");
    }
  }
}

// Where a training step's time goes, by libtorch's profiler: every ATen op and autograd node
// over `steps` steps (after one warm-up), by self time (its time less that of the ops it calls).
// Time outside any recorded op (posegen's own oneDNN forwards, the sampler) is the last row.
// Run at one thread: ops inside at::parallel_for's other threads are not recorded.
void profile_training_step(const std::string& preset, const std::string& precision, bool with_shapes, int steps) {
  namespace profiler = torch::autograd::profiler;
  TrainConfig train;
  train.precision = precision;
  GeneratorTrainingTask task(model_preset(preset), train, bench_dataset(), torch::kCPU);
  auto step = [&] { task.train_step(); };
  step();
  profiler::enableProfilerLegacy(
      torch::profiler::impl::ProfilerConfig(torch::profiler::impl::ProfilerState::CPU, /*report_input_shapes=*/with_shapes));
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < steps; ++i) step();
  const double wall_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
  const auto event_lists = profiler::disableProfilerLegacy();
  struct Totals {
    double self_us = 0;
    int64_t calls = 0;
  };
  std::map<std::string, Totals> by_name;
  double top_level_us = 0;
  for (const auto& events : event_lists) {
    std::vector<std::pair<const profiler::LegacyEvent*, double>> open;  // a pushed range, its children's time
    for (const auto& event : events) {
      if (event.kind() == profiler::EventKind::PushRange) {
        open.emplace_back(&event, 0.0);
      } else if (event.kind() == profiler::EventKind::PopRange && !open.empty()) {
        const auto [push, children_us] = open.back();
        open.pop_back();
        const double elapsed_us = push->cpuElapsedUs(event);
        std::string name = push->name();
        for (const std::string prefix : {"torch::autograd::CppNode<posegen::(anonymous namespace)::", "aten::"})
          if (name.rfind(prefix, 0) == 0) name = name.substr(prefix.size());
        if (with_shapes) {
          for (const auto& shape : push->shapes()) {
            name += " [";
            for (size_t d = 0; d < shape.size(); ++d) name += (d ? "," : "") + std::to_string(shape[d]);
            name += "]";
          }
        }
        Totals& totals = by_name[name];
        totals.self_us += elapsed_us - children_us;
        ++totals.calls;
        (open.empty() ? top_level_us : open.back().second) += elapsed_us;
      }
    }
  }
  std::vector<std::pair<std::string, Totals>> rows(by_name.begin(), by_name.end());
  std::sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) { return a.second.self_us > b.second.self_us; });
  std::printf("%s %s training step, %d steps profiled: %.1f ms a step (with the profiler's own cost)\n",
              preset.c_str(), precision.c_str(), steps, wall_us / steps / 1000);
  std::printf("%-72s %10s %12s %7s\n", "op (aten:: and posegen's autograd nodes unprefixed)", "calls/step",
              "self ms/step", "share");
  for (size_t i = 0; i < rows.size() && i < 40; ++i)
    std::printf("%-72s %10.1f %12.2f %6.1f%%\n", rows[i].first.substr(0, 72).c_str(),
                static_cast<double>(rows[i].second.calls) / steps, rows[i].second.self_us / steps / 1000,
                100 * rows[i].second.self_us / wall_us);
  std::printf("%-72s %10s %12.2f %6.1f%%\n", "(outside any recorded op)", "", (wall_us - top_level_us) / steps / 1000,
              100 * (wall_us - top_level_us) / wall_us);
}

}  // namespace

int main(int argc, char** argv) {
  retain_freed_memory();
  const char* threads_env = std::getenv("POSEGEN_THREADS");
  const int threads = threads_env ? std::atoi(threads_env) : static_cast<int>(std::thread::hardware_concurrency());
  set_thread_count(threads);
  // Our own flags, taken out before Google Benchmark reads the rest.
  bool skip_reference = false;
  std::string profile;
  int kept = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string argument = argv[i];
    if (argument == "--skip-reference") {
      skip_reference = true;
    } else if (argument.rfind("--profile-step=", 0) == 0) {
      profile = argument.substr(15);
    } else {
      argv[kept++] = argv[i];
    }
  }
  argc = kept;
  if (!profile.empty()) {
    // --profile-step=PRESET[:PRECISION][:shapes]: where one training step's time goes, then exit.
    std::vector<std::string> fields;
    for (size_t start = 0, end; start <= profile.size(); start = end + 1) {
      end = std::min(profile.find(':', start), profile.size());
      fields.push_back(profile.substr(start, end - start));
    }
    const bool with_shapes = fields.back() == "shapes";
    if (with_shapes) fields.pop_back();
    profile_training_step(fields[0], fields.size() > 1 ? fields[1] : "fp32", with_shapes, 5);
    return 0;
  }
  if (!skip_reference) compare_with_reference(threads, 8);
  for (const auto& preset : model_preset_names()) {
    for (const std::string precision : {"fp32", "bf16"})
      benchmark::RegisterBenchmark(("train_iteration/" + preset + "/" + precision).c_str(), BM_TrainIteration, preset,
                                   precision, true)
          ->Unit(benchmark::kMillisecond)
          ->Iterations(20);  // a fixed count: the same seeded mix of fed-back and teacher-forced batches every run
    benchmark::RegisterBenchmark(("train_iteration/" + preset + "/fp32-unfused").c_str(), BM_TrainIteration, preset,
                                 "fp32", false)
        ->Unit(benchmark::kMillisecond)
        ->Iterations(20);
    benchmark::RegisterBenchmark(("sample_3000x60/" + preset).c_str(), BM_Sample3000, preset)
        ->Unit(benchmark::kMillisecond)
        ->Iterations(3);
  }
  for (const bool fused : {true, false})
    benchmark::RegisterBenchmark(fused ? "gru_layer_60x128x128/fused-gates" : "gru_layer_60x128x128/libtorch-gates",
                                 BM_GRULayer, fused)
        ->Unit(benchmark::kMillisecond)
        ->MinTime(1.0);
  benchmark::RegisterBenchmark("forward_kinematics_64x60", BM_ForwardKinematics)
      ->Unit(benchmark::kMillisecond)
      ->MinTime(1.0);
  // A GRU cell's gates for one frame of the batch; the same over all 60 frames at
  // once (the teacher-forced path); and a large square product (the BLAS's best case).
  for (const auto& shape : std::vector<std::vector<int64_t>>{{128, 128, 384}, {7680, 128, 384}, {1024, 1024, 1024}}) {
    benchmark::RegisterBenchmark("gemm", BM_Gemm)->Args(shape)->Unit(benchmark::kMicrosecond)->MinTime(1.0);
    benchmark::RegisterBenchmark("dense_gemm", BM_DenseGemm)->Args(shape)->Unit(benchmark::kMicrosecond)->MinTime(1.0);
  }
  benchmark::RegisterBenchmark("evaluate_row/matched_fid_gcn", BM_EvaluateRow)->Unit(benchmark::kSecond)->Iterations(1);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
