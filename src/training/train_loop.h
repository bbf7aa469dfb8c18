// Owns the training machinery every model shares: the iteration loop,
// progress bar, CSV log, loss-curve plot, atomic checkpoints, bit-for-bit
// resume, and stopping on a non-finite loss. A model plugs in as a TrainingTask.
#pragma once
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "models/checkpoint.h"

namespace posegen {

// One model's side of training: how to compute its losses for the next batch,
// backpropagate and apply them, and save or restore everything a bit-for-bit resume needs.
class TrainingTask {
 public:
  virtual ~TrainingTask() = default;
  virtual std::string kind() const = 0;                   // e.g. "generator"; stored in checkpoints
  virtual std::vector<std::string> loss_names() const = 0;  // logged columns, "total" first
  // Losses for the next batch; "total" is what gets minimised.
  virtual std::map<std::string, torch::Tensor> compute_losses() = 0;
  // Backpropagates losses.at("total") and returns every loss as a number, which the loop logs
  // and checks for finiteness before step(). A data-parallel task returns the group's means and
  // leaves the group's mean gradients, both from one collective (so every worker takes the same
  // decisions): on these machines each collective costs milliseconds of thread wake-ups,
  // whatever its size.
  virtual std::map<std::string, double> backward(const std::map<std::string, torch::Tensor>& losses) = 0;
  virtual void step() = 0;  // the optimiser step on the gradients backward() left
  virtual nlohmann::json config_json() const = 0;      // the full config, saved beside checkpoints
  // Throws posegen::Error naming `source` when a saved config is of another model.
  virtual void check_compatible(const nlohmann::json& saved, const std::string& source) const = 0;
  virtual void save_state(torch::serialize::OutputArchive& archive) = 0;
  virtual void load_state(torch::serialize::InputArchive& archive, const std::string& source) = 0;
  // One step outside run_training (tests, benchmarks): compute_losses, backward, step.
  std::map<std::string, double> train_step();
  // Whether this process writes the checkpoint, log and plot (one worker of a group does).
  virtual bool writes_outputs() const { return true; }
};

// Each loss tensor's value, as one process sees it.
std::map<std::string, double> loss_numbers(const std::map<std::string, torch::Tensor>& losses);

struct LoopConfig {
  std::string out_dir;
  int iterations = 50000;
  int checkpoint_every = 500;
  int log_every = 10;
  bool resume = false;
  bool quiet = false;  // no progress output (tests)
};
nlohmann::json to_json(const LoopConfig& config);
// Fails, naming the option, unless iterations, checkpoint_every and log_every are each at least 1.
void check_loop_config(const LoopConfig& config);

// A run's log.csv: its column names ("iteration", the losses..., "iterations_per_second") and
// the values of each column. A file that is not such a table is an error naming it and the row.
struct TrainingLog {
  std::vector<std::string> names;
  std::vector<std::vector<double>> columns;  // one per name, a value per logged iteration
};
TrainingLog read_training_log(const std::string& path);

// Runs (or resumes) training to `iterations`. Writes into out_dir:
// checkpoint.pt, config.json, log.csv and loss.png.
void run_training(TrainingTask& task, const LoopConfig& config);

}  // namespace posegen
