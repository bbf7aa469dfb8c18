#include "cli/commands.h"

#include <algorithm>
#include <filesystem>
#include <functional>
#include <sstream>
#include <tuple>
#include <iostream>
#include <memory>

#include "data/humanact12.h"
#include "data/motion_file.h"
#include "evaluation/ablation.h"
#include "evaluation/evaluate.h"
#include "models/sampling.h"
#include "output/plot.h"
#include "output/render.h"
#include "output/report.h"
#include "skeleton/skeleton.h"
#include "util/error.h"
#include "training/generator_training.h"
#include "training/recognizer_training.h"

namespace posegen::cli {
namespace {

// The action of the subcommand that was parsed; set by its CLI11 callback and
// run after parsing, so library errors are reported by main(), not by CLI11.
std::function<void()> g_selected;

// This process's own command line, for `train --workers N` to start its workers with.
std::vector<std::string> g_command_line;

// The command line less `--workers N`, this executable's absolute path first.
std::vector<std::string> worker_command_line() {
  std::vector<std::string> command{std::filesystem::read_symlink("/proc/self/exe").string()};
  for (size_t i = 1; i < g_command_line.size(); ++i) {
    const std::string& argument = g_command_line[i];
    if (argument == "--workers") {
      ++i;  // and its value
    } else if (argument.rfind("--workers=", 0) != 0) {
      command.push_back(argument);
    }
  }
  return command;
}

void add_data_command(CLI::App& app) {
  auto* command = app.add_subcommand("data", "Summarise a data set: clips, frames, classes, lengths, bones");
  auto directory = std::make_shared<std::string>(), manifest = std::make_shared<std::string>();
  auto fine = std::make_shared<bool>(false);
  command->add_option("--data", *directory, "HumanAct12 folder (Action2Motion layout), checked against the published counts");
  command->add_option("--dataset", *manifest, "dataset manifest (JSON) of any labelled folder of clips");
  command->add_flag("--fine", *fine, "use the 34 fine classes instead of the 12 coarse ones");
  command->callback([=] {
    g_selected = [=] {
      const MotionDataset dataset =
          load_dataset_from(*directory, *manifest, *fine ? LabelLevel::fine : LabelLevel::coarse);
      std::cout << dataset_summary(dataset) << std::flush;
      if (directory->empty()) return;
      check_published_humanact12(dataset, *directory);
      std::cout << "matches the published HumanAct12: 1191 clips, 90099 frames, its 12 coarse class counts\n";
    };
  });
}

void add_convert_command(CLI::App& app) {
  auto* command = app.add_subcommand("convert", "Convert joints files to Lie parameters and back");
  auto options = std::make_shared<ConvertOptions>();
  auto skeleton = std::make_shared<std::string>("humanact12");
  command->add_option("input", options->input, "input .npy: (N, T, 72), (T, 72) or (T, 24, 3)")->required();
  command->add_option("--out", options->output, "output .npy")->required();
  command->add_option("--to", options->to, "target representation")->required()->check(CLI::IsMember({"lie", "joints", "ntu25"}));
  command->add_option("--bones-from", options->bones_from_clip, "joints clip whose bone lengths FK uses");
  command->add_option("--bones-frame", options->bones_frame, "frame of --bones-from to measure")->capture_default_str();
  command->add_option("--bones-mean", options->bones_mean_data, "HumanAct12 folder whose mean bone lengths FK uses");
  command->add_option("--bones-per-frame", options->bones_per_frame_clip,
                      "joints clip of as many frames whose every frame's bone lengths FK uses (exact rebuild)");
  command->add_option("--skeleton", *skeleton, "built-in skeleton name or skeleton JSON file")->capture_default_str();
  command->callback([=] {
    g_selected = [=] { std::cout << convert_motion_file(*options, skeleton_by_name(*skeleton)) << "\n"; };
  });
}

void add_train_command(CLI::App& app) {
  auto* command = app.add_subcommand("train", "Train a generator variant on HumanAct12");
  auto options = std::make_shared<TrainOptions>();
  // Shorthands for the training config's most used keys, applied after every --set.
  auto seed = std::make_shared<std::string>(), batch_size = std::make_shared<std::string>(),
       precision = std::make_shared<std::string>();
  auto print_config = std::make_shared<bool>(false);
  command->add_option("--preset", options->preset, "built-in config (configs/NAME.json): a2m, init, gcn, proposed or proposed-plus")
      ->check(CLI::IsMember(model_preset_names()));
  command->add_option("--config", options->config_file, "config file: {\"model\": {...}, \"training\": {...}}")
      ->check(CLI::ExistingFile);
  command->add_option("--set", options->overrides, "override a config key: model.KEY=VALUE or training.KEY=VALUE")
      ->expected(1)
      ->take_all();
  command->add_flag("--print-config", *print_config, "print the resolved config as JSON (a --config file) and exit");
  command->add_option("--data", options->data_dir, "HumanAct12 folder");
  command->add_option("--dataset", options->dataset_manifest,
                      "dataset manifest (JSON): its classes, skeleton and crop length set the model's");
  command->add_option("--out", options->loop.out_dir, "run directory (checkpoint.pt, config.json, log.csv, loss.png)");
  command->add_option("--iters", options->loop.iterations, "total iterations")->capture_default_str();
  command->add_option("--seed", *seed, "training.seed: initialisation, batches and noise (default 0)");
  command->add_flag("--resume", options->loop.resume, "continue from the run directory's checkpoint");
  command->add_option("--device", options->device, "cpu or cuda")->capture_default_str();
  command->add_option("--checkpoint-every", options->loop.checkpoint_every, "iterations between checkpoints")
      ->capture_default_str();
  command->add_option("--log-every", options->loop.log_every, "iterations between log rows")->capture_default_str();
  command->add_option("--batch-size", *batch_size, "training.batch_size: clips per batch (default 128)");
  command->add_option("--precision", *precision, "training.precision: GEMM operands, fp32 (default) or bf16");
  command->add_option("--workers", options->distributed.workers,
                      "local worker processes, one thread each, splitting each batch (data-parallel, c10d Gloo)")
      ->capture_default_str();
  command->add_option("--rank", options->distributed.rank, "join a group by hand: this worker's rank (0 writes)");
  command->add_option("--world-size", options->distributed.world_size, "join a group by hand: number of workers");
  command->add_option("--master", options->distributed.master, "join a group by hand: rank 0's HOST:PORT");
  command->callback([=] {
    for (const auto& [flag, key, value] : {std::tuple{"--seed", "seed", seed}, std::tuple{"--batch-size", "batch_size", batch_size},
                                           std::tuple{"--precision", "precision", precision}})
      if (command->count(flag) > 0) options->overrides.push_back(std::string("training.") + key + "=" + *value);
    options->worker_command = worker_command_line();
    if (*print_config) {
      g_selected = [=] {
        const GeneratorConfigs configs = resolve_generator_configs(options->preset, options->config_file, options->overrides);
        std::cout << nlohmann::json{{"model", to_json(configs.model)}, {"training", to_json(configs.training)}}.dump(2)
                  << "\n";
      };
      return;
    }
    g_selected = [=] { train_generator(*options); };
  });
}

void add_plot_logs_command(CLI::App& app) {
  auto* command = app.add_subcommand("plot-logs", "Overlay the loss curves of several training runs' log.csv");
  auto logs = std::make_shared<std::vector<std::string>>(), labels = std::make_shared<std::vector<std::string>>();
  auto out = std::make_shared<std::string>();
  command->add_option("logs", *logs, "log.csv files")->required();
  command->add_option("--labels", *labels, "a legend entry per log (default: the paths)");
  command->add_option("--out", *out, "PNG to write")->required();
  command->callback([=] { g_selected = [=] { std::cout << plot_training_logs(*logs, *labels, *out) << "\n"; }; });
}

void add_package_command(CLI::App& app) {
  auto* command = app.add_subcommand("package", "Copy a trained generator run into a folder to ship (no optimiser state)");
  auto run = std::make_shared<std::string>(), out = std::make_shared<std::string>();
  command->add_option("--run", *run, "training run directory")->required();
  command->add_option("--out", *out, "folder to write (e.g. models/default)")->required();
  command->callback([=] { g_selected = [=] { std::cout << package_generator(*run, *out) << "\n"; }; });
}

void add_generate_command(CLI::App& app) {
  auto* command = app.add_subcommand("generate", "Sample motions for an action from a trained model");
  auto options = std::make_shared<GenerateOptions>();
  command->add_option("--model", options->model_dir, "run directory or checkpoint (default: the bundled model)");
  command->add_option("--action", options->action, "action name or index")->required();
  command->add_option("--count", options->count, "sequences")->capture_default_str();
  command->add_option("--frames", options->frames, "frames per sequence (may exceed 60)")->capture_default_str();
  command->add_option("--seed", options->seed, "noise seed")->capture_default_str();
  command->add_option("--out", options->output, "joints .npy, (N, T, 72) float32 metres")->required();
  command->add_option("--labels-out", options->labels_output, "labels .npy (default: OUT_labels.npy)");
  command->add_option("--bones-from", options->bones_from, "take bone lengths from frame 0 of this joints clip");
  command->add_option("--device", options->device, "cpu or cuda")->capture_default_str();
  command->add_option("--interpolate", options->interpolate, "SEED_A SEED_B: move z_f linearly between two seeds")
      ->expected(2);
  command->add_option("--steps", options->steps, "sequences along the interpolation")->capture_default_str();
  command->callback([=] { g_selected = [=] { std::cout << generate_motions(*options) << "\n"; }; });
}

void add_evaluate_command(CLI::App& app) {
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
  command->callback([=] {
    g_selected = [=] {
      options->initial_hidden = parse_initial_hidden(*h0);
      options->protocol = parse_protocol(*protocol);
      std::cout << run_evaluation(*options);
    };
  });
}

void add_ablation_command(CLI::App& app) {
  auto* command = app.add_subcommand("ablation", "Tabulate the four variants' evaluations beside the published rows, with claim verdicts");
  auto evaluations = std::make_shared<std::string>(), json = std::make_shared<std::string>(),
       markdown = std::make_shared<std::string>();
  command->add_option("--evaluations", *evaluations, "folder of real.json, a2m.json, init.json, gcn.json, proposed.json")
      ->required();
  command->add_option("--json", *json, "write the table as JSON");
  command->add_option("--markdown", *markdown, "write the tables and claim verdicts as markdown");
  command->callback([=] {
    g_selected = [=] {
      if (json->empty() && markdown->empty()) std::cout << ablation_markdown(load_ablation(*evaluations));
      else std::cout << write_ablation(*evaluations, *json, *markdown) << "\n";
    };
  });
}

void add_motion_file_options(CLI::App* command, MotionFileOptions& options) {
  command->add_option("motions", options.input, "motions .npy: (N, T, 72), (T, 72) or (T, 24, 3)")->required();
  command->add_option("--index", options.index, "which sequence")->capture_default_str();
  command->add_option("--labels", options.labels, "labels .npy, for captions");
  command->add_option("--skeleton", options.skeleton, "built-in skeleton name or skeleton JSON file")->capture_default_str();
}

void add_render_command(CLI::App& app) {
  auto* command = app.add_subcommand("render", "Draw motions from a file, or freshly sampled: a grid of frames, an overview, a GIF");
  auto options = std::make_shared<RenderFileOptions>();
  auto sampling = std::make_shared<GenerateOptions>();
  add_motion_file_options(command, *options);
  command->get_option("motions")->required(false);
  command->add_option("--action", sampling->action, "instead of a motions file: sample this action (name or index)");
  command->add_option("--model", sampling->model_dir, "model to sample from (default: the bundled model)");
  command->add_option("--count", sampling->count, "sequences to sample")->capture_default_str();
  command->add_option("--frames", sampling->frames, "frames per sampled sequence")->capture_default_str();
  command->add_option("--seed", sampling->seed, "noise seed")->capture_default_str();
  command->add_option("--out", options->output, "figure: .png, .svg or .pdf");
  command->add_option("--gif", options->gif, "animated GIF of sequence --index");
  command->add_option("--mp4", options->mp4, "MP4 of sequence --index (needs ffmpeg)");
  command->add_option("--every", options->every, "frame step between panels")->capture_default_str();
  command->add_option("--fps", options->fps, "GIF frame rate")->capture_default_str();
  command->add_option("--up", options->up, "up axis (x, y, z, -x, -y, -z); default: from the skeleton's spine");
  command->add_flag("--overview", options->overview, "one row per sequence");
  command->callback([=] {
    g_selected = [=] {
      if (options->input.empty() == sampling->action.empty())
        throw Error("posegen render: give a motions file or --action (to sample one), not both or neither");
      if (!options->input.empty()) {
        std::cout << render_motion_file(*options) << "\n";
        return;
      }
      const SampledMotions sampled = sample_action_motions(*sampling);
      const std::vector<std::string> captions(sampled.joints.size(0), sampled.action);
      std::cout << render_motions(*options, sampled.skeleton, sampled.joints, captions) << "\n";
    };
  });
}

void add_export_command(CLI::App& app) {
  auto* command = app.add_subcommand("export", "Export a sequence as BVH, per-frame JSON or npy");
  auto options = std::make_shared<ExportFileOptions>();
  add_motion_file_options(command, *options);
  command->add_option("--bvh", options->bvh, "BVH file");
  command->add_option("--json", options->json, "per-frame joints JSON (for web viewers)");
  command->add_option("--npy", options->npy, "(T, J, 3) float32 joints");
  command->add_option("--fps", options->fps, "frame rate written to the file")->capture_default_str();
  command->callback([=] { g_selected = [=] { std::cout << export_motion_file(*options) << "\n"; }; });
}

void add_report_command(CLI::App& app) {
  auto* command = app.add_subcommand("report", "Write a self-contained HTML report with a 3D viewer");
  auto options = std::make_shared<ReportOptions>();
  command->add_option("--motions", options->motions, "motions .npy: (N, T, 72) joints")->required();
  command->add_option("--labels", options->labels, "labels .npy, (N,)");
  command->add_option("--metrics", options->metrics, "metrics JSON from posegen evaluate --json");
  command->add_option("--run", options->run_dir, "training run directory (for its loss curves)");
  command->add_option("--out", options->output, "report .html")->required();
  command->add_option("--skeleton", options->skeleton, "built-in skeleton name or skeleton JSON file")->capture_default_str();
  command->add_option("--fps", options->fps, "playback frame rate")->capture_default_str();
  command->callback([=] { g_selected = [=] { std::cout << write_report(*options) << "\n"; }; });
}

void add_train_recognizer_command(CLI::App& app) {
  auto* command = app.add_subcommand("train-recognizer", "Train the GCN action recognizer for the paper's metric");
  auto options = std::make_shared<RecognizerTrainOptions>();
  auto holdout = std::make_shared<std::string>("P11,P12");
  options->loop.iterations = 3000;
  command->add_option("--data", options->data_dir, "HumanAct12 folder");
  command->add_option("--dataset", options->dataset_manifest, "or a dataset manifest (JSON); its classes replace --classes");
  command->add_option("--out", options->loop.out_dir, "run directory")->required();
  command->add_option("--classes", options->classes, "coarse or fine")->capture_default_str();
  command->add_option("--holdout-subjects", *holdout,
                      "subjects held out for testing; none trains on all (score the recipe with "
                      "scripts/recognizer-folds.sh)")->capture_default_str();
  command->add_option("--iters", options->loop.iterations, "iterations")->capture_default_str();
  command->add_option("--batch-size", options->batch_size, "clips per batch")->capture_default_str();
  command->add_option("--lr", options->learning_rate, "peak learning rate (cosine decay)")->capture_default_str();
  command->add_option("--max-rotation", options->max_rotation_degrees, "augmentation: degrees about the vertical")
      ->capture_default_str();
  command->add_option("--max-speed-change", options->max_speed_change, "augmentation: relative speed change")
      ->capture_default_str();
  command->add_flag("!--no-mirror", options->mirror, "augmentation: no left/right mirroring");
  command->add_option("--weight-decay", options->weight_decay, "Adam's L2 penalty")->capture_default_str();
  command->add_option("--mixup", options->mixup_alpha, "mixup Beta(alpha, alpha) of training crops; 0: off")
      ->capture_default_str();
  command->add_option("--channels", options->channels, "model: channels of each block")
      ->delimiter(',')
      ->capture_default_str();
  command->add_flag("--velocity-stream", options->velocity_stream, "input: add a joint-velocity stream");
  command->add_flag("--normalize-view", options->normalize_view,
                    "input: turn each crop about the vertical so that frame 0's hips face one way");
  command->add_flag("--canonical-bones", options->canonical_bones,
                    "input: rebuild poses with the training clips' mean bone lengths");
  command->add_option("--schedule-iters", options->schedule_iterations,
                      "iterations the learning-rate decay spans (default: the first run's --iters), so that a run "
                      "stopped and scored at earlier budgets follows the same schedule");
  command->add_option("--seed", options->seed, "seed")->capture_default_str();
  command->add_flag("--resume", options->loop.resume, "continue from the run directory's checkpoint");
  command->add_option("--device", options->device, "cpu or cuda")->capture_default_str();
  command->add_option("--checkpoint-every", options->loop.checkpoint_every, "iterations between checkpoints")
      ->capture_default_str();
  command->callback([=] {
    g_selected = [=] {
      options->holdout_subjects.clear();
      std::stringstream list(*holdout == "none" ? std::string() : *holdout);
      for (std::string item; std::getline(list, item, ',');) {
        if (item.size() < 2 || (item[0] != 'P' && item[0] != 'p') || !std::all_of(item.begin() + 1, item.end(), ::isdigit))
          throw Error("--holdout-subjects " + *holdout + ": expected a list like P11,P12");
        options->holdout_subjects.push_back(std::stoi(item.substr(1)));
      }
      std::cout << train_recognizer(*options) << "\n";
    };
  });
}

}  // namespace

void register_commands(CLI::App& app, int argc, char** argv) {
  g_command_line.assign(argv, argv + argc);
  add_data_command(app);
  add_convert_command(app);
  add_train_command(app);
  add_package_command(app);
  add_plot_logs_command(app);
  add_generate_command(app);
  add_evaluate_command(app);
  add_ablation_command(app);
  add_render_command(app);
  add_export_command(app);
  add_report_command(app);
  add_train_recognizer_command(app);
}

void run_selected(CLI::App&) {
  if (g_selected) g_selected();
}

}  // namespace posegen::cli
