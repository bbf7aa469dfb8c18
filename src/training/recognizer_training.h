// Owns training and scoring the GCN action recognizer (the paper's metric
// network), with subjects held out for testing, on the shared training loop.
#pragma once
#include <string>
#include <vector>

#include "data/humanact12.h"
#include "models/checkpoint.h"
#include "models/recognizer.h"
#include "training/train_loop.h"

namespace posegen {

struct RecognizerTrainOptions {
  std::string classes = "coarse";  // HumanAct12's level, coarse | fine, as recorded in the run's results
  std::vector<int> holdout_subjects = {11, 12};
  int batch_size = 64;
  int frames = 0;                  // crop length; 0: the dataset's crop_length (HumanAct12's 60)
  double learning_rate = 1e-3;   // peak; decays along a cosine to 1% at schedule_iterations
  int schedule_iterations = 0;   // 0: the first run's --iters (a resumed run keeps its saved schedule)
  double label_smoothing = 0.1;
  double weight_decay = 1e-4;    // Adam's L2 penalty
  // Mixup (Zhang et al. 2018): each training crop blended with another of the batch,
  // the loss blended alike, with a Beta(alpha, alpha) weight per crop; 0 turns it off.
  double mixup_alpha = 0;
  // Augmentation of each training crop (held-out subjects differ in size, speed,
  // handedness and how they face the camera).
  double max_rotation_degrees = 45;  // about the vertical
  double max_scale_change = 0.15;    // body size x [1 - c, 1 + c]
  double max_speed_change = 0.2;     // playback speed x [1 - c, 1 + c]
  bool mirror = true;                // left/right mirror image with probability 1/2
  std::vector<int> channels = RecognizerConfig().channels;  // RecognizerConfig::channels, one per block
  bool velocity_stream = false;      // RecognizerConfig::velocity_stream (tried: no gain, see models/recognizer)
  bool normalize_view = false;       // RecognizerConfig::normalize_view (the vertical is inferred from the data)
  bool canonical_bones = false;      // RecognizerConfig::canonical_bones (reference: the training clips' mean)
  uint64_t seed = 0;
  torch::Device device = torch::kCPU;
  LoopConfig loop;
};

// Splits clips by subject: (training, held out).
std::pair<MotionDataset, MotionDataset> split_by_subject(const MotionDataset& dataset, const std::vector<int>& holdout);

// How well the recognizer labels whole clips. The evaluator feeds it crops of the dataset's crop
// length at random starts (padded when a clip is shorter), so a clip is scored on all its crops:
// every start `stride` frames apart, plus the last one.
struct RecognizerScores {
  torch::Tensor confusion;       // (C, C) clip counts, rows the true class; a clip's label is
                                 // the argmax of its crops' mean logits
  double clip_accuracy = 0;      // from `confusion`
  double crop_accuracy = 0;      // over all crops, each on its own
  double first_crop_accuracy = 0;  // the first crop only
};
RecognizerScores score_recognizer(TrainedRecognizer& recognizer, const MotionDataset& clips, int frames = 60,
                                  int stride = 5);
// score_recognizer(...).clip_accuracy.
double recognizer_accuracy(TrainedRecognizer& recognizer, const MotionDataset& clips, int frames = 60);

// `posegen train-recognizer` on loaded clips: trains (or resumes), then measures held-out
// accuracy and writes it to RUN_DIR/heldout.json. Returns the summary line.
std::string train_recognizer(const MotionDataset& dataset, const RecognizerTrainOptions& options);

}  // namespace posegen
