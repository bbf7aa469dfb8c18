// `posegen ablation`: the four variants' evaluations (each seed) beside the published rows, with claim verdicts.
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "evaluation/ablation.h"

namespace posegen::cli {

void add_ablation_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("ablation", "Tabulate the four variants' evaluations beside the published rows, with claim verdicts");
  auto evaluations = std::make_shared<std::string>(), json = std::make_shared<std::string>(),
       markdown = std::make_shared<std::string>();
  auto partial = std::make_shared<bool>(false);
  command->add_option("--evaluations", *evaluations,
                      "folder of real.json, a2m.json, init.json, gcn.json, proposed.json (optional proposed-plus.json; "
                      "more training seeds as VARIANT-seedN.json)")
      ->required();
  command->add_flag("--partial", *partial, "table the variants present; claims that need a missing one read 'not judged'");
  command->add_option("--json", *json, "write the table as JSON");
  command->add_option("--markdown", *markdown, "write the tables and claim verdicts as markdown");
  command->callback([=, &selected] {
    selected = [=] {
      if (json->empty() && markdown->empty()) std::cout << ablation_markdown(load_ablation(*evaluations, *partial));
      else std::cout << write_ablation(*evaluations, *json, *markdown, *partial) << "\n";
    };
  });
}

}  // namespace posegen::cli
