// `posegen train`: trains (or resumes) a generator from a preset or config file with --set
// overrides, alone or as one worker of a data-parallel group (training/generator_training,
// training/distributed).
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <memory>
#include <tuple>

#include "cli/commands.h"
#include "data/dataset.h"
#include "models/config.h"
#include "training/distributed.h"
#include "training/generator_training.h"
#include "training/train_loop.h"
#include "util/error.h"
#include "util/threads.h"

namespace posegen::cli {
namespace {

struct TrainOptions {
  std::string preset;       // a built-in preset, or ...
  std::string config_file;  // ... a config file
  std::vector<std::string> overrides;  // --set model.KEY=VALUE | training.KEY=VALUE, applied in order
  std::string data_dir;          // HumanAct12, or ...
  std::string dataset_manifest;  // ... any dataset's manifest (data/dataset.h)
  std::string device = "cpu";
  LoopConfig loop;
  DistributedConfig distributed;
  // With --workers N: the command line that starts worker r, less its rank flags (program path first).
  std::vector<std::string> worker_command;
};

// The command line less `--workers N`, this executable's absolute path first.
std::vector<std::string> worker_command_line(const std::vector<std::string>& command_line) {
  std::vector<std::string> command{std::filesystem::read_symlink("/proc/self/exe").string()};
  for (size_t i = 1; i < command_line.size(); ++i) {
    const std::string& argument = command_line[i];
    if (argument == "--workers") {
      ++i;  // and its value
    } else if (argument.rfind("--workers=", 0) != 0) {
      command.push_back(argument);
    }
  }
  return command;
}

// The config a run trains: the preset or file, then what fits it to `dataset` (when one is
// given; training/generator_training.h dataset_overrides), then every --set in order.
GeneratorConfigs resolved_configs(const TrainOptions& options, const MotionDataset* dataset) {
  std::vector<std::string> overrides = dataset ? dataset_overrides(*dataset) : std::vector<std::string>();
  overrides.insert(overrides.end(), options.overrides.begin(), options.overrides.end());
  return resolve_generator_configs(options.preset, options.config_file, overrides);
}

// `--print-config`: what a run with these options would train, its dataset's overrides included.
void print_resolved_config(const TrainOptions& options) {
  GeneratorConfigs configs = resolved_configs(options, nullptr);
  if (!options.data_dir.empty() || !options.dataset_manifest.empty()) {
    const MotionDataset dataset = load_dataset_from(options.data_dir, options.dataset_manifest);
    configs = resolved_configs(options, &dataset);
  }
  std::cout << nlohmann::json{{"model", to_json(configs.model)},
                              {"training", to_json(configs.training)},
                              {"sampling", to_json(configs.sampling)}}
                   .dump(2)
            << "\n";
}

// The group options, checked before any data is read: a worker count or world size below 1, a rank
// outside the group, or --rank or --master without a group to join would otherwise train alone.
void check_group(const DistributedConfig& group) {
  if (group.workers < 1) fail("--workers " + std::to_string(group.workers), "must be at least 1");
  check_rank(group.rank, group.world_size);
  if (group.rendezvous_timeout < 1)
    fail("--rendezvous-timeout " + std::to_string(group.rendezvous_timeout), "must be at least 1 second");
  if (group.world_size == 1 && group.workers == 1 && !group.master.empty())
    fail("--master", "joins a group: give --world-size (above 1) and --rank too");
  if (group.workers > 1 && (group.world_size > 1 || !group.master.empty()))
    fail("--workers", "starts its own local group; --rank, --world-size and --master join one by hand");
}

// Builds the config, loads the data set, runs (or resumes) the loop; with --workers or
// --world-size, as one worker of a data-parallel group.
void train_generator(const TrainOptions& options) {
  // Config errors first: they are cheaper to find than loading the data.
  const GeneratorConfigs requested = resolved_configs(options, nullptr);
  check_loop_config(options.loop);
  if (options.loop.out_dir.empty()) fail("posegen train", "--out is required (the run directory)");
  check_group(options.distributed);
  // Before any worker starts, so that it is said once.
  check_batch_split(requested.training.batch_size, std::max(options.distributed.workers, options.distributed.world_size));
  if (options.distributed.world_size > 1) exit_with_parent();
  const MotionDataset dataset = load_dataset_from(options.data_dir, options.dataset_manifest);
  const GeneratorConfigs configs = resolved_configs(options, &dataset);
  const torch::Device device = parse_device(options.device);
  const TrainConfig training =
      options.loop.resume ? training_for_resume(configs.training, options.loop.out_dir) : configs.training;
  GeneratorTrainingTask task(configs.model, training, dataset, device, configs.sampling);
  const DistributedConfig& group = options.distributed;
  std::unique_ptr<DataParallel> parallel;
  std::vector<pid_t> workers;
  if (group.workers > 1) {
    if (options.worker_command.empty()) fail("--workers", "needs the command that starts a worker");
    parallel = std::make_unique<DataParallel>(0, group.workers, "127.0.0.1", 0, [&](uint16_t port) {
      for (int rank = 1; rank < group.workers; ++rank) {
        auto command = options.worker_command;
        for (const std::string& argument : {std::string("--rank"), std::to_string(rank), std::string("--world-size"),
                                            std::to_string(group.workers), std::string("--master"),
                                            "127.0.0.1:" + std::to_string(port)})
          command.push_back(argument);
        workers.push_back(start_worker(command));
      }
    }, std::chrono::seconds(group.rendezvous_timeout));
  } else if (group.world_size > 1) {
    const auto [host, port] = parse_master(group.master, "--master");
    parallel = std::make_unique<DataParallel>(group.rank, group.world_size, host, port, nullptr,
                                              std::chrono::seconds(group.rendezvous_timeout));
  }
  if (parallel) {
    set_thread_count(1);  // a worker per core
    task.join(parallel.get());
  }
  try {
    run_training(task, options.loop);
  } catch (...) {
    stop_workers(workers);
    throw;
  }
  wait_for_workers(workers);
}

}  // namespace

void add_train_command(CLI::App& app, Action& selected, const std::vector<std::string>& command_line) {
  auto* command = app.add_subcommand("train", "Train a generator variant on HumanAct12 or any dataset manifest");
  auto options = std::make_shared<TrainOptions>();
  // Shorthands for the training config's most used keys, applied after every --set.
  auto seed = std::make_shared<std::string>(), batch_size = std::make_shared<std::string>(),
       precision = std::make_shared<std::string>();
  auto print_config = std::make_shared<bool>(false);
  command->add_option("--preset", options->preset, "built-in config (configs/NAME.json): a2m, init, gcn, proposed or proposed-plus")
      ->check(CLI::IsMember(model_preset_names()));
  command->add_option("--config", options->config_file, "config file: {\"model\": {...}, \"training\": {...}}, or a run's config.json to repeat it")
      ->check(CLI::ExistingFile);
  command->add_option("--set", options->overrides, "override a config key: model.KEY=VALUE or training.KEY=VALUE")
      ->expected(1)
      ->take_all();
  command->add_flag("--print-config", *print_config, "print the resolved config as JSON (a --config file) and exit");
  command->add_option("--data", options->data_dir, "HumanAct12 folder");
  command->add_option("--dataset", options->dataset_manifest,
                      "dataset manifest (JSON): its classes, skeleton and crop length set the model's");
  command->add_option("--out", options->loop.out_dir, "run directory (checkpoint.pt, config.json, log.csv, loss.png)");
  command->add_option("--iters", options->loop.iterations, "total iterations")->capture_default_str();
  command->add_option("--seed", *seed, "training.seed: initialisation, batches and noise (default 0)");
  command->add_flag("--resume", options->loop.resume, "continue from the run directory's checkpoint");
  command->add_option("--device", options->device, "cpu or cuda")->capture_default_str();
  command->add_option("--checkpoint-every", options->loop.checkpoint_every, "iterations between checkpoints")
      ->capture_default_str();
  command->add_option("--log-every", options->loop.log_every, "iterations between log rows")->capture_default_str();
  command->add_option("--batch-size", *batch_size, "training.batch_size: clips per batch (default 128)");
  command->add_option("--precision", *precision, "training.precision: GEMM operands, fp32, bf16 or auto (default: bf16 where the CPU has AVX-512 BF16, else fp32; a resumed run keeps its own)");
  command->add_option("--workers", options->distributed.workers,
                      "local worker processes, one thread each, splitting each batch (data-parallel, c10d Gloo)")
      ->capture_default_str();
  command->add_option("--rank", options->distributed.rank, "join a group by hand: this worker's rank (0 writes)");
  command->add_option("--world-size", options->distributed.world_size, "join a group by hand: number of workers");
  command->add_option("--master", options->distributed.master, "join a group by hand: rank 0's HOST:PORT");
  command->add_option("--rendezvous-timeout", options->distributed.rendezvous_timeout,
                      "seconds to wait for every worker of the group to arrive")
      ->capture_default_str();
  command->callback([=, &selected, &command_line] {
    for (const auto& [flag, key, value] : {std::tuple{"--seed", "seed", seed}, std::tuple{"--batch-size", "batch_size", batch_size},
                                           std::tuple{"--precision", "precision", precision}})
      if (command->count(flag) > 0) options->overrides.push_back(std::string("training.") + key + "=" + *value);
    options->worker_command = worker_command_line(command_line);
    if (*print_config) selected = [=] { print_resolved_config(*options); };
    else selected = [=] { train_generator(*options); };
  });
}

}  // namespace posegen::cli
