// `posegen evaluate`: FID, accuracy, diversity, multimodality and first-frame diversity under a
// protocol (evaluation/evaluate).
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "cli/generate.h"
#include "data/npy.h"
#include "evaluation/evaluate.h"
#include "util/files.h"
#include "util/threads.h"

namespace posegen::cli {
namespace {

struct EvaluateOptions {
  EvaluationSources sources;
  EvaluationConfig config;
  std::string device = "cpu";
  std::string json_output, predictions_output;
};

}  // namespace

void add_evaluate_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("evaluate", "FID, accuracy, diversity, multimodality and first-frame diversity");
  auto options = std::make_shared<EvaluateOptions>();
  EvaluationSources& sources = options->sources;
  EvaluationConfig& config = options->config;
  auto h0 = std::make_shared<std::string>("randn");
  command->add_option("--model", sources.model_dir, "evaluate a trained model (run directory)");
  command->add_option("--motions", sources.motions, "evaluate a motions file: (N, T, 72) joints in metres");
  command->add_option("--labels", sources.labels, "labels for --motions: (N,) integers");
  command->add_flag("--real", sources.real, "the real-vs-real reference row");
  command->add_option("--data", sources.data_dir, "HumanAct12 folder (the real motions)");
  command->add_option("--dataset", sources.dataset_manifest, "or a dataset manifest (JSON) of the real motions");
  command->add_option("--classifier", sources.classifier,
                      "Action2Motion classifier (.tar); without it every metric uses --recognizer's features");
  auto protocol = std::make_shared<std::string>("matched");
  command->add_option("--protocol", *protocol,
                      "matched (label-matched, the default), a2m-uniform (Action2Motion's paper) or actor (ACTOR's)")
      ->capture_default_str();
  command->add_flag("--recenter", config.recenter_motions,
                    "--motions: move each motion's frame-0 root to the origin first (default: scored as given)");
  command->add_option("--samples", config.samples, "motions per replication (actor: every clip once instead)")
      ->capture_default_str();
  command->add_option("--replications", config.replications, "replications")->capture_default_str();
  command->add_option("--frames", config.frames, "frames per crop and generated motion (default: --motions' length, else the dataset's crop length)");
  command->add_option("--seed", config.seed, "seed")->capture_default_str();
  command->add_option("--h0", *h0, "classifier initial hidden state: randn (published) or zero")->capture_default_str();
  command->add_flag("--mean-bones", config.mean_bone_lengths, "generated FK uses the dataset mean bone lengths");
  add_sampling_controls(command, config.sampling);  // --model only
  command->add_option("--device", options->device, "cpu or cuda")->capture_default_str();
  command->add_option("--json", options->json_output, "write every metric (mean, ci95, values) as JSON");
  command->add_option("--predictions", options->predictions_output, "write the predicted labels (.npy)");
  command->add_option("--recognizer", sources.recognizer_dir, "GCN recognizer run: adds fid_gcn and accuracy_gcn");
  command->callback([=, &selected] {
    selected = [=] {
      // The flags that need parsing, on copies: this action may run more than once (tests).
      EvaluationConfig resolved_config = options->config;
      resolved_config.initial_hidden = parse_initial_hidden(*h0);
      resolved_config.protocol = parse_protocol(*protocol);
      EvaluationSources resolved_sources = options->sources;
      resolved_sources.device = parse_device(options->device);
      const EvaluationResult result = evaluate(resolved_sources, resolved_config);
      if (!options->json_output.empty())
        write_text_atomically(options->json_output, to_json(result).dump(2) + "\n");
      if (!options->predictions_output.empty()) write_npy(options->predictions_output, result.predictions);
      std::cout << format_table(result);
    };
  });
}

}  // namespace posegen::cli
