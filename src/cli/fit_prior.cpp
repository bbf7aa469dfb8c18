// `posegen fit-prior`: refits a trained model's class prior p(z_f | c) to E_f's aggregate posterior
// over the training crops, as a Gaussian mixture per action, and writes the refitted model as a
// package (training/prior_fit).
#include <cstdio>
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "data/dataset.h"
#include "training/prior_fit.h"

namespace posegen::cli {

void add_fit_prior_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand(
      "fit-prior", "Refit a trained model's class prior p(z_f | c) as a Gaussian mixture per action (no evaluator)");
  auto model = std::make_shared<std::string>(), out = std::make_shared<std::string>();
  auto data_dir = std::make_shared<std::string>(), manifest = std::make_shared<std::string>();
  auto options = std::make_shared<PriorFitOptions>();
  command->add_option("--model", *model, "trained run or package with initial_prior \"class\"")->required();
  command->add_option("--data", *data_dir, "HumanAct12 folder (the model's training data)");
  command->add_option("--dataset", *manifest, "or the dataset manifest (JSON) it trained on");
  command->add_option("--components", options->components,
                      "components per action; 0 (default): the candidate with the lowest held-out KL")
      ->capture_default_str();
  command->add_option("--frames", options->crop_length, "the training crop (default: the dataset's crop length)");
  command->add_option("--seed", options->seed, "seed of the k-means++ start")->capture_default_str();
  command->add_option("--out", *out, "folder to write the refitted model to")->required();
  command->callback([=, &selected] {
    selected = [=] {
      const MotionDataset dataset = load_dataset_from(*data_dir, *manifest);
      TrainedGenerator generator = load_generator(*model, torch::kCPU);
      const PriorFit fit = fit_initial_prior(generator, dataset, *options);
      for (const auto& [components, kl] : fit.held_out_kl)
        std::printf("components %3d: held-out KL bound %.4f nats%s\n", components, kl,
                    components == fit.components ? "  <- chosen" : "");
      std::printf("training clips' KL bound with %d component(s): %.4f nats\n", fit.components, fit.training_kl);
      std::cout << write_refitted_model(*model, generator, fit, *out) << "\n";
    };
  });
}

}  // namespace posegen::cli
