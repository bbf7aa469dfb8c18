// `posegen package`: a trained generator run, less its optimiser state, ready to ship (models/checkpoint).
#include <iostream>
#include <memory>
#include <optional>

#include "cli/commands.h"
#include "models/checkpoint.h"

namespace posegen::cli {

void add_package_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("package", "Copy a trained generator run into a folder to ship (no optimiser state)");
  auto run = std::make_shared<std::string>(), out = std::make_shared<std::string>();
  command->add_option("--run", *run, "training run directory")->required();
  command->add_option("--out", *out, "folder to write (e.g. models/default)")->required();
  auto last = std::make_shared<bool>(false);
  command->add_flag("--last-weights", *last,
                    "a run trained with training.weight_average_decay > 0: ship its last weights, not their moving average");
  auto guidance = std::make_shared<std::optional<double>>();
  command->add_option("--guidance", *guidance,
                      "the package's default classifier-free guidance scale, what generate, render, evaluate and "
                      "Python use unless told otherwise (a model trained with training.condition_dropout > 0)");
  command->callback([=, &selected] {
    selected = [=] {
      std::cout << package_generator(*run, *out, *last ? GeneratorWeights::last : GeneratorWeights::sampling, *guidance)
                << "\n";
    };
  });
}

}  // namespace posegen::cli
