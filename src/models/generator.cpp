#include "models/generator.h"

#include <cmath>

#include "skeleton/kinematics.h"
#include "util/error.h"

namespace posegen {
torch::Tensor frame_conditions(const torch::Tensor& labels, int num_classes, int frames, int time_frames) {
  const int64_t batch = labels.size(0);
  auto options = torch::TensorOptions().dtype(torch::kFloat32).device(labels.device());
  const auto known = labels.ge(0).to(options).unsqueeze(-1);  // (B, 1): 0 for kNoAction
  auto one_hot = (torch::one_hot(labels.clamp_min(0), num_classes).to(options) * known)
                     .unsqueeze(1)
                     .expand({batch, frames, num_classes});
  const int span = time_frames > 0 ? time_frames : frames;
  auto time = (span > 1 ? (torch::arange(frames, options) / static_cast<double>(span - 1)).clamp_max(1.0)
                        : torch::zeros({frames}, options))
                  .view({1, frames, 1})
                  .expand({batch, frames, 1});
  return torch::cat({one_hot, time}, -1);
}

torch::Tensor gaussian_kl(const torch::Tensor& mu_q, const torch::Tensor& logvar_q, const torch::Tensor& mu_p,
                          const torch::Tensor& logvar_p) {
  auto kl = 0.5 * (logvar_p - logvar_q) + (logvar_q.exp() + (mu_q - mu_p).pow(2)) / (2.0 * logvar_p.exp()) - 0.5;
  return kl.sum(-1);
}

torch::Tensor standard_normal_kl(const torch::Tensor& mu, const torch::Tensor& logvar) {
  return -0.5 * (1.0 + logvar - mu.pow(2) - logvar.exp()).sum(-1);
}

torch::Tensor gaussian_log_density(const torch::Tensor& z, const torch::Tensor& mu, const torch::Tensor& logvar) {
  return -0.5 * (logvar + (z - mu).pow(2) / logvar.exp() + std::log(2.0 * M_PI)).sum(-1);
}

SampleNoise draw_sample_noise(int64_t batch, int frames, int latent_size, at::Generator& generator,
                              int prior_components) {
  SampleNoise noise;
  noise.initial = torch::randn({batch, latent_size}, generator, torch::kFloat32);
  noise.frames = torch::randn({batch, frames, latent_size}, generator, torch::kFloat32);
  if (prior_components > 1) noise.component = torch::rand({batch}, generator, torch::kFloat32);
  return noise;
}

TrainingNoise draw_training_noise(const ModelConfig& config, int64_t batch, int frames, at::Generator& generator) {
  // Drawn on the CPU from our own generator so results are the same on any device.
  TrainingNoise noise;
  noise.initial = torch::randn({batch, config.latent_size}, generator, torch::kFloat32);
  noise.frames = torch::randn({batch, frames - (config.initial_frame_vae ? 1 : 0), config.latent_size}, generator,
                              torch::kFloat32);
  return noise;
}

SampleNoise SampleNoise::rows(int64_t start, int64_t count) const {
  const auto narrow = [&](const torch::Tensor& tensor) { return tensor.defined() ? tensor.narrow(0, start, count) : tensor; };
  return {narrow(initial), narrow(frames), narrow(component), narrow(initial_latent)};
}

TrainingNoise TrainingNoise::rows(int64_t start, int64_t count) const {
  return {initial.narrow(0, start, count), frames.narrow(0, start, count)};
}

MotionGeneratorImpl::MotionGeneratorImpl(const ModelConfig& config_, const Skeleton& skeleton_)
    : config(config_), skeleton(skeleton_) {
  const int pose = config.pose_size(), condition = config.condition_size(), hidden = config.hidden_size,
            latent = config.latent_size;
  const bool learn_h0 = config.learnable_initial_hidden;
  posterior = register_module("posterior", GaussianGRU(pose + condition, hidden, latent, config.posterior_layers, learn_h0));
  prior = register_module("prior", GaussianGRU(pose + condition, hidden, latent, config.prior_layers, learn_h0));
  decoder_embed = register_module("decoder_embed", Linear(pose + condition + latent, hidden));
  decoder_gru = register_module("decoder_gru", GRUStack(hidden, hidden, config.decoder_layers, learn_h0));
  if (config.gcn_decoder) {
    gcn_head = register_module("gcn_head", GCNPoseHead(skeleton, hidden, config.gcn_projection_hidden,
                                                       config.gcn_channels, config.gcn_scales, config.gcn_layers));
  } else {
    lie_head = register_module("lie_head", LiePoseHead(hidden, skeleton.num_joints()));
  }
  if (config.initial_frame_vae) {
    // Registered in this order, whatever the options, so the paper's variants initialise as before.
    if (config.initial_encoder_input == "sequence") {
      initial_sequence_encoder = register_module(
          "initial_sequence_encoder", GaussianGRU(pose + condition, config.initial_frame_hidden, latent, 1, learn_h0));
    } else {
      initial_encoder = register_module("initial_encoder", MLP(pose + condition, config.initial_frame_hidden, 2 * latent));
    }
    initial_decoder = register_module("initial_decoder", MLP(latent, config.initial_frame_hidden, pose));
    if (config.initial_prior == "class") {
      const int64_t components = config.initial_prior_components, rows = config.num_classes * components;
      // A mixture's components start apart: identical ones would get identical gradients forever.
      initial_prior_mu = register_parameter(
          "initial_prior_mu", components == 1 ? torch::zeros({rows, latent}) : 0.5 * torch::randn({rows, latent}));
      initial_prior_logvar = register_parameter("initial_prior_logvar", torch::zeros({rows, latent}));
      if (components > 1)
        initial_prior_log_weights =
            register_parameter("initial_prior_log_weights", torch::zeros({config.num_classes, components}));
    }
  }
}

Gaussian MotionGeneratorImpl::class_initial_prior(const torch::Tensor& labels) {
  return Gaussian{torch::Tensor(), initial_prior_mu.index_select(0, labels), initial_prior_logvar.index_select(0, labels)};
}

torch::Tensor MotionGeneratorImpl::class_prior_log_density(const torch::Tensor& z, const torch::Tensor& labels) {
  const int64_t components = config.initial_prior_components, latent = config.latent_size;
  auto mu = initial_prior_mu.view({config.num_classes, components, latent}).index_select(0, labels);  // (B, M, Z)
  auto logvar = initial_prior_logvar.view({config.num_classes, components, latent}).index_select(0, labels);
  auto log_weights = torch::log_softmax(initial_prior_log_weights.index_select(0, labels), -1);  // (B, M)
  return torch::logsumexp(log_weights + gaussian_log_density(z.unsqueeze(1), mu, logvar), -1);  // (B,)
}

torch::Tensor MotionGeneratorImpl::initial_latent(const torch::Tensor& labels, const SampleNoise& noise) {
  auto unit = noise.initial.to(labels.device());  // (B, Z)
  if (!initial_prior_mu.defined()) return unit;   // the paper's N(0, I)
  const int64_t components = config.initial_prior_components;
  torch::Tensor rows = labels;
  if (components > 1) {
    if (!noise.component.defined()) fail("sampling", "a mixture class prior needs the component draws (draw_sample_noise)");
    // Action c's component m is row c * M + m; m by the inverse of the weights' cumulative sum.
    auto cumulative = torch::softmax(initial_prior_log_weights.index_select(0, labels), -1).cumsum(-1);  // (B, M)
    auto component = (cumulative < noise.component.to(labels.device()).unsqueeze(1)).sum(-1).clamp_max(components - 1);
    rows = labels * components + component;
  }
  return reparameterise(initial_prior_mu.index_select(0, rows), initial_prior_logvar.index_select(0, rows), unit).z;
}

Gaussian MotionGeneratorImpl::first_frame_posterior(const torch::Tensor& first_poses,
                                                   const torch::Tensor& first_conditions) {
  auto stats = initial_encoder->forward(torch::cat({first_poses, first_conditions}, -1)).chunk(2, -1);  // (B, Z) x 2
  return Gaussian{torch::Tensor(), stats[0], stats[1]};
}

std::vector<torch::Tensor> MotionGeneratorImpl::prepare_decoder() {
  return config.gcn_decoder ? gcn_head->mixing_matrices() : std::vector<torch::Tensor>();
}

torch::Tensor MotionGeneratorImpl::decode(const torch::Tensor& hidden, const std::vector<torch::Tensor>& mixing) {
  return config.gcn_decoder ? gcn_head->forward(hidden, mixing) : lie_head->forward(hidden);
}

MotionGeneratorImpl::FirstFrame MotionGeneratorImpl::first_frame(const torch::Tensor& poses,
                                                                const torch::Tensor& conditions,
                                                                const torch::Tensor& initial) {
  FirstFrame result;
  const auto first_condition = conditions.select(1, 0);  // (B, C)
  const int64_t batch = first_condition.size(0);
  if (!config.initial_frame_vae) {
    // Action2Motion: a zero "previous pose" before frame 1.
    result.previous_pose = torch::zeros({batch, config.pose_size()}, first_condition.options());
    return result;
  }
  if (poses.defined() && initial_sequence_encoder) {
    // E_f(P, c_1): the GRU's Gaussian after the crop's last frame.
    auto inputs = torch::cat({poses, first_condition.unsqueeze(1).expand({batch, poses.size(1), -1})}, -1);
    auto& encoder = *initial_sequence_encoder;
    auto last_hidden = encoder.gru->sequence(encoder.embed(inputs)).select(1, -1);  // (B, H)
    auto stats = encoder.heads(last_hidden).chunk(2, -1);                            // (B, Z) x 2
    result.initial = reparameterise(stats[0], stats[1], initial);
  } else if (poses.defined()) {
    Gaussian q = first_frame_posterior(poses.select(1, 0), first_condition);
    result.initial = reparameterise(q.mu, q.logvar, initial);
  } else {
    result.initial = Gaussian{initial, torch::Tensor(), torch::Tensor()};  // sampling: z_f as drawn
  }
  result.previous_pose = initial_decoder->forward(result.initial.z);  // p0_hat, (B, P)
  return result;
}

TrainingForward MotionGeneratorImpl::forward_train(const torch::Tensor& poses, const torch::Tensor& labels,
                                                   bool feed_predictions, const TrainingNoise& noise,
                                                   const torch::Tensor& condition_labels) {
  const int64_t batch = poses.size(0), frames = poses.size(1);
  const int pose_size = config.pose_size();
  const auto device = poses.device();
  auto flat = poses.reshape({batch, frames, pose_size});  // (B, T, P)
  auto conditions = frame_conditions(condition_labels.defined() ? condition_labels : labels, config.num_classes,
                                     frames);  // (B, T, C)
  // With the initial-frame VAE, frame 1 is generated from z_f; the per-frame
  // prior and posterior start at frame 2.
  const int64_t first_latent_frame = config.initial_frame_vae ? 1 : 0;
  const int64_t latent_frames = frames - first_latent_frame;

  auto initial_noise = noise.initial.to(device);  // (B, Z)
  auto frame_noise = noise.frames.to(device);     // (B, T', Z)
  FirstFrame start = first_frame(flat, conditions, initial_noise);

  auto posterior_inputs = torch::cat({flat, conditions}, -1).narrow(1, first_latent_frame, latent_frames);
  Gaussian q = posterior->sequence(posterior_inputs, frame_noise);  // (B, T', Z)
  auto latents = config.initial_frame_vae ? torch::cat({start.initial.z.unsqueeze(1), q.z}, 1) : q.z;  // (B, T, Z)

  torch::Tensor prior_mu, prior_logvar, predicted;
  if (!feed_predictions) {
    // Every input is known up front: run each GRU over the whole sequence at once.
    auto previous = torch::cat({start.previous_pose.unsqueeze(1), flat.narrow(1, 0, frames - 1)}, 1);  // (B, T, P)
    auto prior_inputs = torch::cat({previous, conditions}, -1);
    Gaussian p = prior->sequence(prior_inputs.narrow(1, first_latent_frame, latent_frames), torch::Tensor());
    prior_mu = p.mu, prior_logvar = p.logvar;
    predicted = decode(decoder_gru->sequence(decoder_embed(torch::cat({prior_inputs, latents}, -1))), prepare_decoder());
  } else {
    Unrolled unrolled = unroll(start, conditions, latents, torch::Tensor());
    prior_mu = unrolled.prior_mu, prior_logvar = unrolled.prior_logvar;
    predicted = unrolled.poses;
  }

  TrainingForward result;
  result.poses = predicted;  // (B, T, J, 3)
  result.kld = gaussian_kl(q.mu, q.logvar, prior_mu, prior_logvar).mean(0).sum();
  if (!config.initial_frame_vae) {
    result.kld_f = torch::zeros({}, poses.options());
  } else if (initial_prior_mu.defined() && config.initial_prior_components > 1) {
    // A mixture has no closed-form KL: the one-sample estimate log q(z_f) - log p(z_f | c) at the z_f drawn above.
    const auto& q = start.initial;
    result.kld_f = (gaussian_log_density(q.z, q.mu, q.logvar) - class_prior_log_density(q.z, labels)).mean();
  } else if (initial_prior_mu.defined()) {
    Gaussian class_prior = class_initial_prior(labels);
    result.kld_f = gaussian_kl(start.initial.mu, start.initial.logvar, class_prior.mu, class_prior.logvar).mean();
  } else {
    result.kld_f = standard_normal_kl(start.initial.mu, start.initial.logvar).mean();
  }
  return result;
}

MotionGeneratorImpl::Unrolled MotionGeneratorImpl::unroll(const FirstFrame& start, const torch::Tensor& conditions,
                                                          const torch::Tensor& latents,
                                                          const torch::Tensor& frame_noise,
                                                          const torch::Tensor& prefix, PrefixReading reading,
                                                          double guidance) {
  const int64_t batch = conditions.size(0), frames = conditions.size(1);
  // Guided, every frame runs two branches in one batch of 2B rows: rows 0..B-1 with the action,
  // rows B..2B-1 without it; `guide` combines them into the B rows that go on.
  const bool guided = guidance != 1.0;
  const auto guide = [&](const torch::Tensor& branches) {  // (2B, ...) -> (B, ...)
    const auto with_action = branches.narrow(0, 0, batch), without_action = branches.narrow(0, batch, batch);
    return without_action + guidance * (with_action - without_action);
  };
  const auto both = [&](const torch::Tensor& rows) { return guided ? torch::cat({rows, rows}) : rows; };
  const int64_t branch_rows = guided ? 2 * batch : batch;
  torch::Tensor branch_conditions = conditions;  // (2B | B, T, C)
  if (guided) {
    auto without_action = conditions.clone();
    without_action.narrow(-1, 0, config.num_classes).zero_();  // kNoAction's condition, the time counter kept
    branch_conditions = torch::cat({conditions, without_action});
  }
  const int64_t pose_size = config.pose_size(), condition_size = config.condition_size();
  const int64_t latent = config.latent_size, hidden = config.hidden_size;
  const int64_t first_latent_frame = config.initial_frame_vae ? 1 : 0;
  const int64_t given_latents = latents.defined() ? latents.size(1) : 0;
  const bool latents_given = given_latents == frames;  // training: no frame draws its own z_t
  const int64_t prefix_frames = prefix.defined() ? prefix.size(1) : 0;
  // Read as the model's own poses, a given pose is matched by its bone directions alone: its joints
  // on unit bones, for all given frames at once (B, K, J, 3).
  torch::Tensor prefix_directions;
  if (prefix_frames > 0 && reading == PrefixReading::own_poses)
    prefix_directions = forward_kinematics(skeleton, prefix.reshape({batch, prefix_frames, -1, 3}),
                                           torch::ones({config.num_joints}, prefix.options()));
  // Every weight below enters a product once a frame: sum each one's gradient in one buffer.
  SharedWeightGradients shared_weight_gradients;
  // Only the previous pose changes with what the model generates, so the rest of both input
  // projections (condition, and the given latents) is one product over all frames, and the
  // fed-back pose goes through both projections in one product per frame.
  const auto& prior_weight = prior->embed->weight;     // (H, P + C)
  const auto& decoder_weight = decoder_embed->weight;  // (H, P + C + Z)
  const auto pose_weight = torch::cat({prior_weight.narrow(1, 0, pose_size), decoder_weight.narrow(1, 0, pose_size)});
  // Split into frames by one unbind, not a select per frame: each select's backward would
  // write its frame's gradient into a zero-filled (B, T, H) tensor and add that to the rest, a
  // cost that grows with T^2 (about a sixth of the a2m step at 60 frames); unbind's is one stack.
  const auto prior_rest = dense_linear(branch_conditions, prior_weight.narrow(1, pose_size, condition_size),
                                       prior->embed->bias)
                              .unbind(1);  // T x (B, H)
  const auto branch_latents = latents.defined() ? both(latents) : latents;  // (2B | B, K, Z)
  const auto decoder_rest =
      (latents_given ? dense_linear(torch::cat({branch_conditions, branch_latents}, -1),
                                    decoder_weight.narrow(1, pose_size, condition_size + latent), decoder_embed->bias)
                     : dense_linear(branch_conditions, decoder_weight.narrow(1, pose_size, condition_size),
                                    decoder_embed->bias))
          .unbind(1);  // T x (B, H)
  // Sampling only: z_t comes from the prior frame by frame, so its part of the product cannot be precomputed.
  const auto latent_weight =
      latents_given ? torch::Tensor() : decoder_weight.narrow(1, pose_size + condition_size, latent).contiguous();  // (H, Z)

  auto prior_state = prior->gru->initial_state(branch_rows);
  auto decoder_state = decoder_gru->initial_state(branch_rows);
  const auto mixing = prepare_decoder();
  std::vector<torch::Tensor> mus, logvars, outputs;
  torch::Tensor previous = start.previous_pose;  // (B, P)
  for (int64_t t = 0; t < frames; ++t) {
    const auto from_pose = dense_linear(both(previous), pose_weight, torch::Tensor());  // (2B | B, 2H)
    const bool latent_given = t < given_latents;
    torch::Tensor z;  // (2B | B, Z)
    if (t >= first_latent_frame) {
      Gaussian p = prior->step_embedded(from_pose.narrow(1, 0, hidden) + prior_rest[t], prior_state,
                                        latent_given || guided ? torch::Tensor() : frame_noise.select(1, t));
      mus.push_back(p.mu);
      logvars.push_back(p.logvar);
      if (latent_given) {
        z = branch_latents.select(1, t);
      } else if (guided) {  // one draw from the guided Gaussian, for both branches
        z = both(reparameterise(guide(p.mu), guide(p.logvar), frame_noise.select(1, t)).z);
      } else {
        z = p.z;
      }
    } else {
      z = both(start.initial.z);
    }
    auto decoder_input = from_pose.narrow(1, hidden, hidden) + decoder_rest[t];  // (2B | B, H)
    if (!latents_given) decoder_input = decoder_input + dense_linear(z, latent_weight, torch::Tensor());
    auto pose = decode(decoder_gru->step(decoder_input, decoder_state), mixing);  // (2B | B, J, 3)
    if (guided) pose = guide(pose);                                               // (B, J, 3)
    if (t < prefix_frames) {
      const auto given = prefix.select(1, t).reshape_as(pose);  // (B, J, 3)
      if (prefix_directions.defined()) {
        pose = inverse_kinematics_near(skeleton, prefix_directions.select(1, t), pose);
        pose.select(1, 0).copy_(given.select(1, 0));  // the root's position as given
      } else {
        pose = given;
      }
    }
    outputs.push_back(pose);
    previous = pose.reshape({batch, pose_size});
  }
  Unrolled result;
  result.poses = torch::stack(outputs, 1);
  if (!mus.empty()) result.prior_mu = torch::stack(mus, 1), result.prior_logvar = torch::stack(logvars, 1);
  return result;
}

torch::Tensor MotionGeneratorImpl::sample(const torch::Tensor& labels, const SampleNoise& noise,
                                          const torch::Tensor& given_prefix, PrefixReading reading, int time_frames,
                                          double guidance) {
  const int64_t batch = labels.size(0), frames = noise.frames.size(1), pose_size = config.pose_size();
  const auto device = labels.device();
  auto conditions = frame_conditions(labels, config.num_classes, static_cast<int>(frames), time_frames);  // (B, T, C)
  const auto frame_noise = noise.frames.to(device);  // (B, T, Z)
  if (!given_prefix.defined()) {
    torch::Tensor initial;
    if (config.initial_frame_vae)
      initial = noise.initial_latent.defined() ? noise.initial_latent.to(device) : initial_latent(labels, noise);
    FirstFrame start = first_frame(torch::Tensor(), conditions, initial);
    return unroll(start, conditions, torch::Tensor(), frame_noise, torch::Tensor(), PrefixReading::ground_truth,
                  guidance)
        .poses;  // (B, T, J, 3)
  }
  // Read the prefix as training reads a clip, drawing from the posteriors with the sample's own
  // noise: z_f from E_f (with the initial-frame VAE), then the per-frame posterior's z_t up to the
  // prefix's end. Their means would be atypical latents (a Gaussian's mean lies far closer to its
  // centre than its draws do), and the decoder was trained on draws.
  const int64_t prefix_frames = given_prefix.size(1);
  if (prefix_frames < 1 || prefix_frames >= frames)
    fail("prefix", "needs at least 1 frame and fewer than the " + std::to_string(frames) + " frames sampled");
  auto prefix = given_prefix.to(device, torch::kFloat32).reshape({-1, prefix_frames, pose_size}).expand(
      {batch, prefix_frames, pose_size});  // (B, K, P)
  const auto prefix_conditions = conditions.narrow(1, 0, prefix_frames);  // (B, K, C)
  FirstFrame start = first_frame(prefix, prefix_conditions, noise.initial.to(device));
  const int64_t first_latent_frame = config.initial_frame_vae ? 1 : 0;
  std::vector<torch::Tensor> latents;  // (B, K', Z) pieces
  if (config.initial_frame_vae) latents.push_back(start.initial.z.unsqueeze(1));
  if (prefix_frames > first_latent_frame) {
    auto inputs = torch::cat({prefix, prefix_conditions}, -1).narrow(1, first_latent_frame, prefix_frames - first_latent_frame);
    latents.push_back(
        posterior->sequence(inputs, frame_noise.narrow(1, first_latent_frame, prefix_frames - first_latent_frame)).z);
  }
  return unroll(start, conditions, torch::cat(latents, 1), frame_noise, prefix, reading, guidance).poses;  // (B, T, J, 3)
}

}  // namespace posegen
