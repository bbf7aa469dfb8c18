// Owns the motion generator: the per-frame conditional VAE of Action2Motion,
// with the paper's initial-frame VAE and GCN decoder switched on by the
// config. All four ablation variants are this one module.
#pragma once
#include <optional>

#include <torch/torch.h>

#include "models/config.h"
#include "models/layers.h"
#include "skeleton/skeleton.h"

namespace posegen {

// The label of a condition without its action: its one-hot part is all zeros. A model trained with
// the action dropped now and then (training.condition_dropout) learns that condition as "any
// action", which classifier-free guidance samples against.
constexpr int64_t kNoAction = -1;

// The condition c_t = [one-hot action, t / (T - 1)]: (B,) labels -> (B, T, classes + 1), a label of
// kNoAction giving a zero one-hot. With `time_frames` (0: T) the counter runs from 0 to 1 over that
// many frames and stays at 1 after them.
torch::Tensor frame_conditions(const torch::Tensor& labels, int num_classes, int frames, int time_frames = 0);

// KL(N(mu_q, var_q) || N(mu_p, var_p)), summed over the latent dims: (..., Z) -> (...).
torch::Tensor gaussian_kl(const torch::Tensor& mu_q, const torch::Tensor& logvar_q, const torch::Tensor& mu_p,
                          const torch::Tensor& logvar_p);
// KL(N(mu, var) || N(0, I)) = -1/2 sum_j (1 + log var_j - mu_j^2 - var_j): (..., Z) -> (...).
torch::Tensor standard_normal_kl(const torch::Tensor& mu, const torch::Tensor& logvar);
// log N(z; mu, diag(exp(logvar))), summed over the latent dims: (..., Z) -> (...).
torch::Tensor gaussian_log_density(const torch::Tensor& z, const torch::Tensor& mu, const torch::Tensor& logvar);

// How a sample's given first poses are fed to its prior and decoder as previous poses (the
// posterior and E_f read them by IK, as they read every training clip).
enum class PrefixReading {
  // Each in the parameters nearest the model's own output for that frame (inverse_kinematics_near):
  // what sampling feeds it, so it carries on as from motion of its own. IK's parameters (angles in
  // [0, pi], no twist) instead left it less often doing the action asked for (results README,
  // "Directing the motion").
  own_poses,
  // By IK, as teacher forcing feeds a training clip.
  ground_truth,
};

struct TrainingForward {
  torch::Tensor poses;  // (B, T, J, 3) predicted poses
  torch::Tensor kld;    // scalar: sum over frames of the batch-mean KL(q_t || p_t)
  torch::Tensor kld_f;  // scalar: batch-mean initial-frame KL (0 without the initial-frame VAE)
};

// Standard-normal draws for one sampling call, drawn up front in a fixed order,
// so interpolation can change z_f while holding the per-frame noise.
struct SampleNoise {
  torch::Tensor initial;  // (B, Z): z_f for the initial-frame VAE
  torch::Tensor frames;   // (B, T, Z): per-frame prior noise
  // (B,) uniform in [0, 1): which component of a mixture class prior z_f comes from; drawn
  // after the rest, and only for initial_prior_components > 1, so other models' draws stay put.
  torch::Tensor component;
  // (B, Z) or undefined: z_f itself, which then bypasses the prior (interpolation sets it).
  torch::Tensor initial_latent;
  // Rows [start, start + count) of every tensor that is set.
  SampleNoise rows(int64_t start, int64_t count) const;
};
SampleNoise draw_sample_noise(int64_t batch, int frames, int latent_size, at::Generator& generator,
                              int prior_components = 1);

// The reparameterisation noise of one training batch, drawn for the whole batch in a fixed order
// (z_f's, then the per-frame posterior's), so that workers each taking rows of one batch use the
// numbers a single process would.
struct TrainingNoise {
  torch::Tensor initial;  // (B, Z), drawn for every config (unused without the initial-frame VAE)
  torch::Tensor frames;   // (B, T', Z), T' = frames with a per-frame latent
  TrainingNoise rows(int64_t start, int64_t count) const;
};
TrainingNoise draw_training_noise(const ModelConfig& config, int64_t batch, int frames, at::Generator& generator);

struct MotionGeneratorImpl : torch::nn::Module {
  MotionGeneratorImpl(const ModelConfig& config, const Skeleton& skeleton);

  // Teacher-forced pass over ground-truth poses (B, T, J, 3) with labels (B,).
  // With feed_predictions the prior and decoder see the model's own previous
  // prediction, otherwise the ground truth; the posterior always sees the truth.
  // `noise` is the posterior's reparameterisation noise (draw_training_noise) for these rows.
  // `condition_labels` (B,), where given, are the labels the per-frame conditions carry (kNoAction
  // for a crop trained without its action); z_f's class prior always takes `labels`.
  TrainingForward forward_train(const torch::Tensor& poses, const torch::Tensor& labels, bool feed_predictions,
                                const TrainingNoise& noise, const torch::Tensor& condition_labels = {});

  // Samples poses (B, T, J, 3) for labels (B,) from the learned prior. Given `prefix` poses
  // (B | 1, K, J, 3), 1 <= K < T, the motion starts with them: the model reads them as it reads a
  // training clip (latents drawn from E_f and the posterior with the sample's noise, the GRUs fed
  // the given poses as `reading` says), returns them as its first K frames and samples frames K..
  // on from there. `time_frames` as frame_conditions'.
  // `guidance` s != 1 is classifier-free guidance (Ho and Salimans, 2021) for a model trained with
  // condition dropout: every frame runs with the action and without it (kNoAction), and the prior's
  // mean and log-variance and the decoded pose are each u + s (c - u) of the two branches' (u
  // without, c with); the one z_t drawn and the guided pose are what both branches take next. z_f
  // comes from the action's prior as without guidance. 1: the model as trained; 0: the model
  // without its action.
  torch::Tensor sample(const torch::Tensor& labels, const SampleNoise& noise, const torch::Tensor& prefix = {},
                       PrefixReading reading = PrefixReading::own_poses, int time_frames = 0, double guidance = 1.0);
  // z_f (B, Z) drawn from the prior with `noise` (initial, and component for a mixture):
  // N(0, I), or the action's Gaussian, or a component of the action's mixture.
  torch::Tensor initial_latent(const torch::Tensor& labels, const SampleNoise& noise);
  // E_f's q(z_f | p_1, c_1) (initial_encoder_input "first_frame"): first poses (B, P) and their
  // conditions c_1 (B, C) -> mu and logvar (B, Z), z undefined.
  Gaussian first_frame_posterior(const torch::Tensor& first_poses, const torch::Tensor& first_conditions);

  ModelConfig config;
  Skeleton skeleton;
  GaussianGRU prior{nullptr}, posterior{nullptr};
  Linear decoder_embed{nullptr};
  GRUStack decoder_gru{nullptr};
  LiePoseHead lie_head{nullptr};   // a2m / init
  GCNPoseHead gcn_head{nullptr};   // gcn / proposed
  MLP initial_encoder{nullptr};    // E_f: [p_1, c_1] -> (mu_f, logvar_f)
  GaussianGRU initial_sequence_encoder{nullptr};  // E_f with initial_encoder_input "sequence": [p_t, c_1] over the crop
  MLP initial_decoder{nullptr};    // D_f: z_f -> p0_hat
  // initial_prior "class": p(z_f | c) = N(mu_c, exp(logvar_c)), one row per action, both (K, Z).
  // Zero at initialisation, so training starts from the paper's N(0, I). With M =
  // initial_prior_components > 1 both are (K * M, Z), row c * M + m being action c's component m,
  // and the mixture weights are softmax(initial_prior_log_weights[c]), (K, M).
  torch::Tensor initial_prior_mu, initial_prior_logvar, initial_prior_log_weights;

 private:
  // (..., H) -> (..., J, 3); `mixing` is the GCN head's per-sequence precomputation (empty for a2m).
  torch::Tensor decode(const torch::Tensor& hidden, const std::vector<torch::Tensor>& mixing);
  std::vector<torch::Tensor> prepare_decoder();
  // The "previous pose" for frame 1 and, with the initial-frame VAE, z_f's Gaussian.
  struct FirstFrame {
    torch::Tensor previous_pose;  // (B, P)
    Gaussian initial;             // undefined without the initial-frame VAE
  };
  // `poses` (B, T, P) are the ground truth in training, where z_f comes from E_f with
  // reparameterisation noise `initial` (B, Z) (also when sampling from a given prefix); when
  // sampling from the prior `poses` is undefined and `initial` is z_f itself.
  // `conditions` (B, T, C).
  FirstFrame first_frame(const torch::Tensor& poses, const torch::Tensor& conditions, const torch::Tensor& initial);
  // initial_prior "class" with one component: p(z_f | c) for labels (B,), mu and logvar (B, Z).
  Gaussian class_initial_prior(const torch::Tensor& labels);
  // log p(z_f | c) under a mixture class prior: z (B, Z), labels (B,) -> (B,).
  torch::Tensor class_prior_log_density(const torch::Tensor& z, const torch::Tensor& labels);
  // The frame-by-frame pass shared by sampling and the fed-back training pass: each frame's prior
  // sees [previous pose, c_t] and the decoder [previous pose, c_t, z_t]. For the first K frames
  // of `latents` (B, K, Z) (training: z_f then the posterior's, K = T) the decoder uses them and the
  // prior only scores; after them z_t is drawn from the prior with `frame_noise` (B, T, Z), and z_f
  // from `start` at frame 1. Given `prefix` (B, K, P) poses, those are frames 0..K-1's output and
  // previous poses, whatever the decoder makes of them, in the parameters `reading` says.
  // `guidance` as sample's.
  struct Unrolled {
    torch::Tensor poses;                   // (B, T, J, 3)
    torch::Tensor prior_mu, prior_logvar;  // (B, T', Z), the frames with a per-frame latent
  };
  Unrolled unroll(const FirstFrame& start, const torch::Tensor& conditions, const torch::Tensor& latents,
                  const torch::Tensor& frame_noise, const torch::Tensor& prefix = torch::Tensor(),
                  PrefixReading reading = PrefixReading::ground_truth, double guidance = 1.0);
};
TORCH_MODULE(MotionGenerator);

}  // namespace posegen
