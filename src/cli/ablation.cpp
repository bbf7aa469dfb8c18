// `posegen ablation`: the four variants' evaluations beside the published rows, with claim verdicts.
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "evaluation/ablation.h"

namespace posegen::cli {

void add_ablation_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("ablation", "Tabulate the four variants' evaluations beside the published rows, with claim verdicts");
  auto evaluations = std::make_shared<std::string>(), json = std::make_shared<std::string>(),
       markdown = std::make_shared<std::string>();
  command->add_option("--evaluations", *evaluations, "folder of real.json, a2m.json, init.json, gcn.json, proposed.json")
      ->required();
  command->add_option("--json", *json, "write the table as JSON");
  command->add_option("--markdown", *markdown, "write the tables and claim verdicts as markdown");
  command->callback([=, &selected] {
    selected = [=] {
      if (json->empty() && markdown->empty()) std::cout << ablation_markdown(load_ablation(*evaluations));
      else std::cout << write_ablation(*evaluations, *json, *markdown) << "\n";
    };
  });
}

}  // namespace posegen::cli
