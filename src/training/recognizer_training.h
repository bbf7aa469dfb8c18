// Owns training and loading of the GCN action recognizer (the paper's metric
// network), with subjects held out for testing, on the shared training loop.
#pragma once
#include <string>
#include <vector>

#include "data/humanact12.h"
#include "models/recognizer.h"
#include "training/train_loop.h"

namespace posegen {

struct RecognizerTrainOptions {
  std::string data_dir;
  std::string classes = "coarse";            // coarse | fine
  std::vector<int> holdout_subjects = {11, 12};
  int batch_size = 64;
  int frames = 60;
  double learning_rate = 1e-3;
  uint64_t seed = 0;
  std::string device = "cpu";
  LoopConfig loop;
};

// Splits clips by subject: (training, held out).
std::pair<MotionDataset, MotionDataset> split_by_subject(const MotionDataset& dataset, const std::vector<int>& holdout);

struct TrainedRecognizer {
  RecognizerConfig config;
  Skeleton skeleton;
  LabelLevel level = LabelLevel::coarse;
  std::vector<int> holdout_subjects;
  ActionRecognizer model{nullptr};
  int64_t iteration = 0;
  // joints (N, T, J, 3), frame 0's root at the origin -> features and logits, in chunks.
  ActionRecognizerImpl::Output run(const torch::Tensor& joints);
};
TrainedRecognizer load_recognizer(const std::string& run_dir);

// Accuracy on clips (first `frames` frames, padded when shorter), as the evaluator crops them.
double recognizer_accuracy(TrainedRecognizer& recognizer, const MotionDataset& clips, int frames = 60);

// `posegen train-recognizer`: trains (or resumes), then measures held-out accuracy
// and writes it to RUN_DIR/heldout.json. Returns the summary line.
std::string train_recognizer(const RecognizerTrainOptions& options);

}  // namespace posegen
