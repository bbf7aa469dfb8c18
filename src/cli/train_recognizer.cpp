// `posegen train-recognizer`: trains the GCN action recognizer on a dataset's clips, subjects
// held out, and scores it (training/recognizer_training).
#include <algorithm>
#include <iostream>
#include <memory>
#include <sstream>

#include "cli/commands.h"
#include "data/dataset.h"
#include "training/recognizer_training.h"
#include "util/error.h"
#include "util/threads.h"

namespace posegen::cli {

void add_train_recognizer_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("train-recognizer", "Train the GCN action recognizer for the paper's metric");
  auto options = std::make_shared<RecognizerTrainOptions>();
  auto holdout = std::make_shared<std::string>("P11,P12");
  options->loop.iterations = 3000;
  auto data_dir = std::make_shared<std::string>(), manifest = std::make_shared<std::string>();
  auto device = std::make_shared<std::string>("cpu");
  command->add_option("--data", *data_dir, "HumanAct12 folder");
  command->add_option("--dataset", *manifest, "or a dataset manifest (JSON); its classes replace --classes");
  command->add_option("--out", options->loop.out_dir, "run directory")->required();
  command->add_option("--classes", options->classes, "coarse or fine")->capture_default_str();
  command->add_option("--holdout-subjects", *holdout,
                      "subjects held out for testing; none trains on all (score the recipe with "
                      "scripts/recognizer-folds.sh)")->capture_default_str();
  command->add_option("--iters", options->loop.iterations, "iterations")->capture_default_str();
  command->add_option("--batch-size", options->batch_size, "clips per batch")->capture_default_str();
  command->add_option("--frames", options->frames,
                      "crop length in frames (default: the dataset's crop length, HumanAct12's 60)");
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
  command->add_option("--device", *device, "cpu or cuda")->capture_default_str();
  command->add_option("--checkpoint-every", options->loop.checkpoint_every, "iterations between checkpoints")
      ->capture_default_str();
  command->callback([=, &selected] {
    selected = [=] {
      options->holdout_subjects.clear();
      std::stringstream list(*holdout == "none" ? std::string() : *holdout);
      for (std::string item; std::getline(list, item, ',');) {
        if (item.size() < 2 || (item[0] != 'P' && item[0] != 'p') || !std::all_of(item.begin() + 1, item.end(), ::isdigit))
          throw Error("--holdout-subjects " + *holdout + ": expected a list like P11,P12");
        options->holdout_subjects.push_back(std::stoi(item.substr(1)));
      }
      options->device = parse_device(*device);
      if (options->classes != "coarse" && options->classes != "fine")
        fail("--classes " + options->classes, "use coarse or fine");
      const LabelLevel level = options->classes == "fine" ? LabelLevel::fine : LabelLevel::coarse;
      std::cout << train_recognizer(load_dataset_from(*data_dir, *manifest, level), *options) << "\n";
    };
  });
}

}  // namespace posegen::cli
