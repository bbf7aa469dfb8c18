// `posegen plot-logs`: several training runs' loss curves overlaid (util/chart).
#include "cli/plot_logs.h"

#include <algorithm>
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "training/train_loop.h"
#include "util/chart.h"
#include "util/error.h"

namespace posegen::cli {

std::string plot_training_logs(const std::vector<std::string>& logs, const std::vector<std::string>& labels,
                               const std::string& out) {
  if (logs.empty()) fail("plot-logs", "no logs given");
  if (!labels.empty() && labels.size() != logs.size())
    fail("--labels", std::to_string(labels.size()) + " labels for " + std::to_string(logs.size()) + " logs");
  std::vector<TrainingLog> tables;
  for (const auto& log : logs) tables.push_back(read_training_log(log));
  // The loss columns: every column of the first log but the iteration and the speed.
  std::vector<std::string> names;
  for (const auto& name : tables.front().names)
    if (name != "iteration" && name != "iterations_per_second") names.push_back(name);
  std::vector<std::vector<Curve>> panels(names.size());
  for (size_t l = 0; l < tables.size(); ++l) {
    const auto& table = tables[l];
    for (size_t p = 0; p < names.size(); ++p) {
      const auto found = std::find(table.names.begin(), table.names.end(), names[p]);
      if (found == table.names.end()) fail(logs[l], "has no '" + names[p] + "' column");
      panels[p].push_back(Curve{labels.empty() ? logs[l] : labels[l], table.columns[0],
                                table.columns[found - table.names.begin()]});
    }
  }
  plot_curve_panels(out, names, panels);
  return "wrote " + out + " (" + std::to_string(names.size()) + " panels, " + std::to_string(logs.size()) + " runs)";
}


void add_plot_logs_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("plot-logs", "Overlay the loss curves of several training runs' log.csv");
  auto logs = std::make_shared<std::vector<std::string>>(), labels = std::make_shared<std::vector<std::string>>();
  auto out = std::make_shared<std::string>();
  command->add_option("logs", *logs, "log.csv files")->required();
  command->add_option("--labels", *labels, "a legend entry per log (default: the paths)");
  command->add_option("--out", *out, "PNG to write")->required();
  command->callback([=, &selected] { selected = [=] { std::cout << plot_training_logs(*logs, *labels, *out) << "\n"; }; });
}

}  // namespace posegen::cli
