// `posegen evaluate`: FID, accuracy, diversity, multimodality and first-frame diversity under a
// protocol (evaluation/evaluate).
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "evaluation/evaluate.h"

namespace posegen::cli {

void add_evaluate_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("evaluate", "FID, accuracy, diversity, multimodality and first-frame diversity");
  auto options = std::make_shared<EvaluationOptions>();
  auto h0 = std::make_shared<std::string>("randn");
  command->add_option("--model", options->model_dir, "evaluate a trained model (run directory)");
  command->add_option("--motions", options->motions, "evaluate a motions file: (N, T, 72) joints in metres");
  command->add_option("--labels", options->labels, "labels for --motions: (N,) integers");
  command->add_flag("--real", options->real, "the real-vs-real reference row");
  command->add_option("--data", options->data_dir, "HumanAct12 folder (the real motions)");
  command->add_option("--dataset", options->dataset_manifest, "or a dataset manifest (JSON) of the real motions");
  command->add_option("--classifier", options->classifier,
                      "Action2Motion classifier (.tar); without it every metric uses --recognizer's features");
  auto protocol = std::make_shared<std::string>("matched");
  command->add_option("--protocol", *protocol,
                      "matched (label-matched, the default), a2m-uniform (Action2Motion's paper) or actor (ACTOR's)")
      ->capture_default_str();
  command->add_flag("--recenter", options->recenter_motions,
                    "--motions: move each motion's frame-0 root to the origin first (default: scored as given)");
  command->add_option("--samples", options->samples, "motions per replication (actor: every clip once instead)")
      ->capture_default_str();
  command->add_option("--replications", options->replications, "replications")->capture_default_str();
  command->add_option("--seed", options->seed, "seed")->capture_default_str();
  command->add_option("--h0", *h0, "classifier initial hidden state: randn (published) or zero")->capture_default_str();
  command->add_flag("--mean-bones", options->mean_bone_lengths, "generated FK uses the dataset mean bone lengths");
  command->add_option("--device", options->device, "cpu or cuda")->capture_default_str();
  command->add_option("--json", options->json_output, "write every metric (mean, ci95, values) as JSON");
  command->add_option("--predictions", options->predictions_output, "write the predicted labels (.npy)");
  command->add_option("--recognizer", options->recognizer_dir, "GCN recognizer run: adds fid_gcn and accuracy_gcn");
  command->callback([=, &selected] {
    selected = [=] {
      options->initial_hidden = parse_initial_hidden(*h0);
      options->protocol = parse_protocol(*protocol);
      std::cout << run_evaluation(*options);
    };
  });
}

}  // namespace posegen::cli
