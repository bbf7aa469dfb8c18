#include "training/train_loop.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "util/chart.h"
#include "util/error.h"
#include "util/files.h"

namespace posegen {
namespace fs = std::filesystem;

TrainingLog read_training_log(const std::string& path) {
  std::ifstream in(path);
  if (!in) fail(path, "cannot be read");
  TrainingLog log;
  std::string line;
  if (!std::getline(in, line)) fail(path, "is empty, not a training log");
  std::stringstream header(line);
  for (std::string name; std::getline(header, name, ',');) log.names.push_back(name);
  if (log.names.empty() || log.names.front() != "iteration") fail(path, "is not a training log (no iteration column)");
  log.columns.resize(log.names.size());
  int row = 1;
  while (std::getline(in, line)) {
    ++row;
    std::stringstream cells(line);
    size_t column = 0;
    for (std::string cell; std::getline(cells, cell, ','); ++column) {
      char* end = nullptr;
      const double value = std::strtod(cell.c_str(), &end);
      if (column >= log.names.size() || end == cell.c_str() || *end != '\0')
        fail(path, "row " + std::to_string(row) + " is not " + std::to_string(log.names.size()) + " numbers");
      log.columns[column].push_back(value);
    }
    if (column != log.names.size())
      fail(path, "row " + std::to_string(row) + " has " + std::to_string(column) + " of " +
                     std::to_string(log.names.size()) + " columns");
  }
  return log;
}


nlohmann::json to_json(const LoopConfig& config) {
  return {{"iterations", config.iterations},
          {"checkpoint_every", config.checkpoint_every},
          {"log_every", config.log_every}};
}

namespace {

struct LogTable {
  std::vector<std::string> columns;          // "iteration", losses..., "iterations_per_second"
  std::vector<std::vector<double>> rows;

  void load(const std::string& path, int64_t up_to_iteration) {
    std::ifstream in(path);
    std::string line;
    if (!std::getline(in, line)) return;
    while (std::getline(in, line)) {
      std::vector<double> row;
      std::stringstream fields(line);
      std::string field;
      while (std::getline(fields, field, ',')) row.push_back(std::stod(field));
      if (row.size() == columns.size() && row[0] <= up_to_iteration) rows.push_back(row);
    }
  }
  std::string csv() const {
    std::ostringstream out;
    for (size_t i = 0; i < columns.size(); ++i) out << (i ? "," : "") << columns[i];
    out << "\n" << std::setprecision(8);
    for (const auto& row : rows) {
      for (size_t i = 0; i < row.size(); ++i) out << (i ? "," : "") << row[i];
      out << "\n";
    }
    return out.str();
  }
};

std::string format_duration(double seconds) {
  const int64_t total = static_cast<int64_t>(seconds);
  std::ostringstream out;
  if (total >= 3600) out << total / 3600 << "h";
  out << std::setw(2) << std::setfill('0') << (total % 3600) / 60 << "m" << std::setw(2) << total % 60 << "s";
  return out.str();
}

void save_checkpoint(TrainingTask& task, const LoopConfig& config, int64_t iteration, const LogTable& log) {
  torch::serialize::OutputArchive archive;
  write_checkpoint_header(archive, {task.kind(), task.config_json(), iteration});
  // Whatever draws from libtorch's default generator (dropout) resumes where it left off.
  archive.write("default_rng_state", at::detail::getDefaultCPUGenerator().get_state());
  task.save_state(archive);
  const std::string path = run_checkpoint_path(config.out_dir);
  write_atomically(path, [&](std::ostream& out) { archive.save_to(out); });
  // config.json is rewritten with each checkpoint, so that it always describes the checkpoint beside it
  // (a launch killed before its first checkpoint leaves the last one's config, not its own target).
  write_text_atomically((fs::path(config.out_dir) / "config.json").string(),
                        nlohmann::json{{"kind", task.kind()}, {"config", task.config_json()}, {"loop", to_json(config)},
                                       {"iteration", iteration}}
                            .dump(2) + "\n");
  write_text_atomically((fs::path(config.out_dir) / "log.csv").string(), log.csv());
  std::vector<std::string> loss_columns(log.columns.begin() + 1, log.columns.end() - 1);
  std::vector<std::vector<double>> series(loss_columns.size());
  std::vector<double> iterations;
  for (const auto& row : log.rows) {
    iterations.push_back(row[0]);
    for (size_t i = 0; i < loss_columns.size(); ++i) series[i].push_back(row[i + 1]);
  }
  plot_loss_curves((fs::path(config.out_dir) / "loss.png").string(), iterations, loss_columns, series);
}

}  // namespace

std::map<std::string, double> loss_numbers(const std::map<std::string, torch::Tensor>& losses) {
  std::map<std::string, double> values;
  for (const auto& [name, value] : losses) values[name] = value.item<double>();
  return values;
}

std::map<std::string, double> TrainingTask::train_step() {
  const auto values = backward(compute_losses());
  step();
  return values;
}

void check_loop_config(const LoopConfig& config) {
  for (const auto& [value, option] : {std::pair{config.iterations, "--iters"},
                                      std::pair{config.checkpoint_every, "--checkpoint-every"},
                                      std::pair{config.log_every, "--log-every"}})
    if (value < 1) fail(std::string(option) + " " + std::to_string(value), "must be at least 1");
}

void run_training(TrainingTask& task, const LoopConfig& config) {
  check_loop_config(config);
  const bool writer = task.writes_outputs();
  if (writer) fs::create_directories(config.out_dir);
  const std::string checkpoint = run_checkpoint_path(config.out_dir);
  LogTable log;
  log.columns.push_back("iteration");
  for (const auto& name : task.loss_names()) log.columns.push_back(name);
  log.columns.push_back("iterations_per_second");

  int64_t iteration = 0;
  if (config.resume) {
    torch::serialize::InputArchive archive;
    CheckpointHeader header = open_checkpoint(checkpoint, archive, task.kind());
    task.check_compatible(header.config, checkpoint);
    task.load_state(archive, checkpoint);
    // Checkpoints from before this state was saved resume without it (their tasks
    // drew nothing from the default generator while training).
    torch::Tensor default_rng_state;
    if (archive.try_read("default_rng_state", default_rng_state)) {
      at::Generator default_generator = at::detail::getDefaultCPUGenerator();  // a handle to the same state
      default_generator.set_state(default_rng_state);
    }
    iteration = header.iteration;
    log.load((fs::path(config.out_dir) / "log.csv").string(), iteration);
  } else if (fs::exists(checkpoint)) {
    fail(checkpoint, "already exists: pass --resume to continue it, or choose another --out");
  }
  const bool interactive = isatty(STDERR_FILENO);
  auto last_time = std::chrono::steady_clock::now();
  const auto start_time = last_time;
  const int64_t start_iteration = iteration;
  int64_t last_logged = iteration;
  while (iteration < config.iterations) {
    const auto values = task.backward(task.compute_losses());
    for (const auto& [name, number] : values) {
      if (!std::isfinite(number))
        fail(config.out_dir, "loss '" + name + "' is " + (std::isnan(number) ? "NaN" : "Inf") + " at iteration " +
                                 std::to_string(iteration + 1) + "; stopped, last good checkpoint kept at " + checkpoint);
    }
    task.step();
    ++iteration;

    if (iteration % config.log_every == 0 || iteration == config.iterations) {
      const auto now = std::chrono::steady_clock::now();
      const double seconds = std::chrono::duration<double>(now - last_time).count();
      const double rate = (iteration - last_logged) / std::max(seconds, 1e-9);
      last_time = now;
      last_logged = iteration;
      std::vector<double> row = {static_cast<double>(iteration)};
      for (const auto& name : task.loss_names()) row.push_back(values.at(name));
      row.push_back(rate);
      log.rows.push_back(row);
      if (!config.quiet && writer) {
        const double overall = (iteration - start_iteration) /
                                std::max(std::chrono::duration<double>(now - start_time).count(), 1e-9);
        std::ostringstream line;
        const int width = 24;
        const int filled = static_cast<int>(width * iteration / config.iterations);
        line << "[" << std::string(filled, '=') << std::string(width - filled, ' ') << "] " << iteration << "/"
             << config.iterations << std::fixed << std::setprecision(4);
        for (const auto& name : task.loss_names()) line << " " << name << " " << values.at(name);
        line << std::setprecision(2) << " | " << overall << " it/s | ETA "
             << format_duration((config.iterations - iteration) / std::max(overall, 1e-9));
        if (interactive) {
          std::cerr << "\r" << line.str() << "   " << std::flush;
        } else if (iteration % (config.log_every * 10) == 0 || iteration == config.iterations) {
          std::cerr << line.str() << "\n";
        }
      }
    }
    if (writer && (iteration % config.checkpoint_every == 0 || iteration == config.iterations))
      save_checkpoint(task, config, iteration, log);
  }
  if (interactive && !config.quiet && writer) std::cerr << "\n";
}

}  // namespace posegen
