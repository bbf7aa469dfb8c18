// `posegen plot-logs`: several training runs' loss curves overlaid (output/plot).
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "output/plot.h"

namespace posegen::cli {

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
