// `posegen data`: summarises a dataset and checks a HumanAct12 folder against the published counts.
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "data/dataset.h"
#include "data/humanact12.h"

namespace posegen::cli {

void add_data_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("data", "Summarise a data set: clips, frames, classes, lengths, bones");
  auto directory = std::make_shared<std::string>(), manifest = std::make_shared<std::string>();
  auto fine = std::make_shared<bool>(false);
  command->add_option("--data", *directory, "HumanAct12 folder (Action2Motion layout), checked against the published counts");
  command->add_option("--dataset", *manifest, "dataset manifest (JSON) of any labelled folder of clips");
  command->add_flag("--fine", *fine, "use the 34 fine classes instead of the 12 coarse ones");
  command->callback([=, &selected] {
    selected = [=] {
      const MotionDataset dataset =
          load_dataset_from(*directory, *manifest, *fine ? LabelLevel::fine : LabelLevel::coarse);
      std::cout << dataset_summary(dataset) << std::flush;
      if (directory->empty()) return;
      check_published_humanact12(dataset, *directory);
      std::cout << "matches the published HumanAct12: 1191 clips, 90099 frames, its 12 coarse class counts\n";
    };
  });
}

}  // namespace posegen::cli
