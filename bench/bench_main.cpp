// posegen benchmarks: one training iteration (batch 128, 60 frames) in fp32 and bf16, and
// sampling 3000 sequences of 60 frames, for each variant; peak memory is reported as a
// counter (max RSS of the process so far, in MiB); and, for the roofline, the
// machine's matrix-multiply rate at the step's shapes, through libtorch (OpenBLAS's AVX2 kernels
// here) and through posegen's inference GEMM (oneDNN's AVX-512 sgemm); and, with ../shared, one
// full evaluation row (20 x 3000, matched, with fid_gcn) of the bundled model.
//
//   build/bench/posegen_bench [--benchmark_filter=...]   (threads: POSEGEN_THREADS, default all)
// It first prints the a2m step (fp32 and bf16) against the PyTorch-eager reference, side by
// side (both keeping freed memory, see retain_freed_memory()). scripts/benchmark-table.sh runs
// it at 1 and 2 threads, adds two worker processes, and writes the README's table.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "data/humanact12.h"
#include "evaluation/evaluate.h"
#include "models/dense.h"
#include "models/generator.h"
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

// fused_gates: false times the step with the GRU gates as libtorch's elementwise ops.
void BM_TrainIteration(benchmark::State& state, const std::string& preset, const std::string& precision,
                       bool fused_gates) {
  FusedGatesScope gates(fused_gates);
  TrainConfig train;
  train.precision = precision;
  GeneratorTrainingTask task(model_preset(preset), train, bench_dataset(), torch::kCPU);
  for (auto _ : state) {
    auto losses = task.compute_losses();
    task.apply(losses.at("total"));
  }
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
  FusedGatesScope gates(fused_gates);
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
    auto step = [&] {
      auto losses = task.compute_losses();
      task.apply(losses.at("total"));
    };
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

}  // namespace

int main(int argc, char** argv) {
  retain_freed_memory();
  const char* threads_env = std::getenv("POSEGEN_THREADS");
  const int threads = threads_env ? std::atoi(threads_env) : static_cast<int>(std::thread::hardware_concurrency());
  set_thread_count(threads);
  compare_with_reference(threads, 8);
  for (const auto& preset : model_preset_names()) {
    for (const std::string precision : {"fp32", "bf16"})
      benchmark::RegisterBenchmark(("train_iteration/" + preset + "/" + precision).c_str(), BM_TrainIteration, preset,
                                   precision, true)
          ->Unit(benchmark::kMillisecond)
          ->Iterations(20);  // a fixed count: the same seeded mix of fed-back and teacher-forced batches every run
    if (fused_gates_available())
      benchmark::RegisterBenchmark(("train_iteration/" + preset + "/fp32-libtorch-gates").c_str(), BM_TrainIteration,
                                   preset, "fp32", false)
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
