#include <cmath>
#include <algorithm>
#include <limits>
#include <optional>

#include <gtest/gtest.h>

#include "models/generator.h"
#include "models/layers.h"
#include "models/recognizer.h"
#include "skeleton/kinematics.h"
#include "training/generator_training.h"
#include "util/error.h"
#include "util/files.h"
#include "test_helpers.h"

using namespace posegen;

namespace {

struct Inputs {
  torch::Tensor joints, poses, labels;
};

Inputs random_inputs(int batch, int frames) {
  torch::manual_seed(3);
  Inputs in;
  // Plausible joints: FK of small random rotations with unit-ish bones.
  auto pose = torch::randn({batch, frames, 24, 3}) * 0.3;
  in.joints = forward_kinematics(humanact12_skeleton(), pose, torch::full({24}, 0.2));
  in.poses = inverse_kinematics(humanact12_skeleton(), in.joints);
  in.labels = torch::arange(batch, torch::kLong) % 12;
  return in;
}

// A preset name, or "sequence-encoder": proposed-plus with E_f over the whole crop, the one
// combination of the extension's options no preset has.
ModelConfig variant_config(const std::string& name) {
  if (name != "sequence-encoder") return model_preset(name);
  ModelConfig config = model_preset("proposed-plus");
  config.initial_encoder_input = "sequence";
  return config;
}

}  // namespace

class EveryVariant : public ::testing::TestWithParam<std::string> {};

TEST_P(EveryVariant, ShapesOfTrainingAndSampling) {
  torch::manual_seed(0);
  MotionGenerator model(variant_config(GetParam()), humanact12_skeleton());
  auto in = random_inputs(4, 10);
  auto rng = at::detail::createCPUGenerator(1);
  for (bool feed : {false, true}) {
    auto out = model->forward_train(in.poses, in.labels, feed, draw_training_noise(model->config, 4, 10, rng));
    EXPECT_EQ(out.poses.sizes(), (std::vector<int64_t>{4, 10, 24, 3}));
    EXPECT_EQ(out.kld.dim(), 0);
    EXPECT_EQ(out.kld_f.dim(), 0);
    EXPECT_GT(out.kld.item<float>(), 0.0f);
    if (model->config.initial_frame_vae) {
      EXPECT_GT(out.kld_f.item<float>(), 0.0f);
    } else {
      EXPECT_EQ(out.kld_f.item<float>(), 0.0f);
    }
  }
  torch::NoGradGuard no_grad;
  auto samples = model->sample(in.labels, draw_sample_noise(4, 75, 30, rng));
  EXPECT_EQ(samples.sizes(), (std::vector<int64_t>{4, 75, 24, 3}));
  // Axis-angles are bounded by pi.
  EXPECT_LE(samples.narrow(2, 1, 23).abs().max().item<float>(), static_cast<float>(M_PI));
}
// The frame-by-frame pass splits each input projection into a per-frame product of the fed-back
// pose and one product over all frames for the rest, and teacher forcing runs each GRU over the
// whole sequence at once; both must compute exactly the literal formula, written out here one
// frame at a time: prior on [previous pose, c_t], decoder on [previous pose, c_t, z_t]. Without
// the initial-frame VAE the first "previous pose" is zero; with it (the paper's change 1) it is
// p0_hat = D_f(z_f), frame 1 is D(z_f, p0_hat, c_1) with no prior step, and the per-frame prior
// and posterior start at frame 2. Checked in sampling (z_t from the prior), in the fed-back
// training pass and in the teacher-forced one (z_t from the posterior, the prior only scored).
TEST_P(EveryVariant, FrameByFramePassIsTheLiteralFormula) {
  torch::manual_seed(0);
  MotionGenerator model(variant_config(GetParam()), humanact12_skeleton());
  const bool initial_vae = model->config.initial_frame_vae;
  const int64_t batch = 5, frames = 9, pose_size = 72, first_latent_frame = initial_vae ? 1 : 0;
  auto in = random_inputs(batch, frames);
  auto flat = in.poses.reshape({batch, frames, pose_size});  // (B, T, P)
  auto conditions = frame_conditions(in.labels, 12, frames);  // (B, T, C)
  // `initial_latent` (B, Z) is z_f (initial-frame VAE only); `given_latents` (B, T', Z) the
  // posterior's z_t for frames first_latent_frame.., or undefined to draw z_t from the prior with
  // `noise` (B, T, Z); `truth` (B, T, P) the teacher-forced previous poses, or undefined to feed back.
  const auto literal = [&](const torch::Tensor& initial_latent, const torch::Tensor& given_latents,
                           const torch::Tensor& noise, const torch::Tensor& truth) {
    auto prior_state = model->prior->gru->initial_state(batch);
    auto decoder_state = model->decoder_gru->initial_state(batch);
    auto previous = initial_vae ? model->initial_decoder->forward(initial_latent) : torch::zeros({batch, pose_size});
    std::vector<torch::Tensor> poses, mus, logvars;
    for (int64_t t = 0; t < frames; ++t) {
      if (truth.defined() && t > 0) previous = truth.select(1, t - 1);
      auto prior_input = torch::cat({previous, conditions.select(1, t)}, -1);
      torch::Tensor z;
      if (t < first_latent_frame) {
        z = initial_latent;
      } else {
        auto p = model->prior->step_embedded(model->prior->embed(prior_input), prior_state,
                                             noise.defined() ? noise.select(1, t) : torch::Tensor());
        mus.push_back(p.mu);
        logvars.push_back(p.logvar);
        z = given_latents.defined() ? given_latents.select(1, t - first_latent_frame) : p.z;
      }
      auto hidden = model->decoder_gru->step(model->decoder_embed(torch::cat({prior_input, z}, -1)), decoder_state);
      auto pose = model->config.gcn_decoder ? model->gcn_head->forward(hidden) : model->lie_head->forward(hidden);
      poses.push_back(pose);
      previous = pose.reshape({batch, pose_size});
    }
    return std::vector<torch::Tensor>{torch::stack(poses, 1), torch::stack(mus, 1), torch::stack(logvars, 1)};
  };
  {
    torch::NoGradGuard no_grad;
    auto rng = at::detail::createCPUGenerator(2);
    auto noise = draw_sample_noise(batch, frames, 30, rng);
    auto initial_latent = initial_vae ? model->initial_latent(in.labels, noise) : torch::Tensor();
    auto expected = literal(initial_latent, torch::Tensor(), noise.frames, torch::Tensor())[0];
    EXPECT_TRUE(torch::allclose(model->sample(in.labels, noise), expected, 1e-4, 1e-5));
  }
  // Training: z_f from E_f(p_1, c_1), or E_f(P, c_1) (a GRU's Gaussian after the crop's last
  // frame), reparameterised with the noise's `initial`; the posterior's noise covers the frames
  // with a per-frame latent.
  auto rng = at::detail::createCPUGenerator(3);
  auto noise = draw_training_noise(model->config, batch, frames, rng);
  torch::Tensor initial_latent;
  if (initial_vae) {
    const auto first_condition = conditions.select(1, 0);  // (B, C)
    Gaussian q_f;
    if (model->config.initial_encoder_input == "sequence") {
      auto whole_crop = model->initial_sequence_encoder->sequence(
          torch::cat({flat, first_condition.unsqueeze(1).expand({batch, frames, -1})}, -1), torch::Tensor());
      q_f = Gaussian{torch::Tensor(), whole_crop.mu.select(1, frames - 1), whole_crop.logvar.select(1, frames - 1)};
    } else {
      q_f = model->first_frame_posterior(flat.select(1, 0), first_condition);
    }
    initial_latent = q_f.mu + (0.5 * q_f.logvar).exp() * noise.initial;
  }
  auto q = model->posterior->sequence(
      torch::cat({flat, conditions}, -1).narrow(1, first_latent_frame, frames - first_latent_frame), noise.frames);
  for (bool feed : {true, false}) {
    auto out = model->forward_train(in.poses, in.labels, feed, noise);
    auto expected = literal(initial_latent, q.z, torch::Tensor(), feed ? torch::Tensor() : flat);
    EXPECT_TRUE(torch::allclose(out.poses, expected[0], 1e-4, 1e-5)) << "feed " << feed;
    // The prior's scores enter the loss through the KL.
    auto literal_kld = gaussian_kl(q.mu, q.logvar, expected[1], expected[2]).mean(0).sum();
    EXPECT_NEAR(out.kld.item<double>(), literal_kld.item<double>(), 1e-4 * literal_kld.item<double>()) << "feed " << feed;
  }
}

TEST_P(EveryVariant, EveryParameterGetsAGradient) {
  torch::manual_seed(0);
  const ModelConfig config = variant_config(GetParam());
  MotionGenerator model(config, humanact12_skeleton());
  auto in = random_inputs(4, 8);
  auto rng = at::detail::createCPUGenerator(2);
  for (bool feed : {false, true}) {
    model->zero_grad();
    auto out = model->forward_train(in.poses, in.labels, feed, draw_training_noise(config, 4, 8, rng));
    auto lengths = bone_lengths(humanact12_skeleton(), in.joints);
    auto loss = reconstruction_loss(humanact12_skeleton(), out.poses, in.joints, lengths) + 0.001 * out.kld +
                0.001 * out.kld_f;
    loss.backward();
    for (const auto& item : model->named_parameters()) {
      ASSERT_TRUE(item.value().grad().defined()) << item.key() << " (feed " << feed << ")";
      EXPECT_GT(item.value().grad().abs().sum().item<double>(), 0.0) << item.key() << " (feed " << feed << ")";
    }
  }
  bool has_initial_frame_modules = false, has_learned_h0 = false, has_gcn = false;
  for (const auto& item : model->named_parameters()) {
    has_initial_frame_modules |= item.key().rfind("initial_", 0) == 0;
    has_learned_h0 |= item.key().find("initial_hidden") != std::string::npos;
    has_gcn |= item.key().find("residual_mask") != std::string::npos;
  }
  EXPECT_EQ(has_initial_frame_modules, config.initial_frame_vae);  // E_f and D_f only where (1) is on
  EXPECT_EQ(has_learned_h0, config.learnable_initial_hidden);
  EXPECT_EQ(has_gcn, config.gcn_decoder);
}

INSTANTIATE_TEST_SUITE_P(Presets, EveryVariant,
                         ::testing::Values("a2m", "init", "gcn", "proposed", "proposed-plus", "sequence-encoder"),
                         [](const auto& info) {
                           std::string name = info.param;
                           for (char& c : name) c = c == '-' ? '_' : c;
                           return name;
                         });

// The extension's class prior: sampling draws z_f from the requested action's own Gaussian, and the
// initial-frame KL is taken against that Gaussian rather than N(0, I).
TEST(InitialFrame, ClassPriorSamplesAndScoresAgainstTheActionsGaussian) {
  torch::manual_seed(0);
  MotionGenerator model(model_preset("proposed-plus"), humanact12_skeleton());
  ASSERT_TRUE(model->initial_prior_mu.defined());
  EXPECT_EQ(model->initial_prior_mu.sizes(), (std::vector<int64_t>{12, 30}));
  // At initialisation the class prior is N(0, I): the paper's.
  EXPECT_EQ(model->initial_prior_mu.abs().sum().item<double>(), 0.0);
  EXPECT_EQ(model->initial_prior_logvar.abs().sum().item<double>(), 0.0);
  torch::NoGradGuard no_grad;
  model->initial_prior_mu.copy_(torch::randn({12, 30}) * 2.0);
  model->initial_prior_logvar.fill_(-40.0);  // sigma about 2e-9: a sample is the class mean
  auto labels = torch::tensor({3, 7, 3}, torch::kLong);
  auto rng = at::detail::createCPUGenerator(4);
  auto noise = draw_sample_noise(3, 1, 30, rng);
  auto first = model->sample(labels, noise);  // (3, 1, J, 3): frame 1 decoded from p0_hat and z_f
  // Same action, different noise: the same first frame; another action: another one.
  EXPECT_TRUE(torch::allclose(first[0], first[2], 1e-5, 1e-6));
  EXPECT_FALSE(torch::allclose(first[0], first[1], 1e-2, 1e-2));
  // The standard prior would have used the noise itself: z_f = noise.
  MotionGenerator standard(model_preset("proposed"), humanact12_skeleton());
  EXPECT_FALSE(standard->initial_prior_mu.defined());
  // Training: kld_f is KL(q(z_f | p_1, c_1) || N(mu_c, var_c)) for each row's own action.
  model->initial_prior_logvar.fill_(0.5);
  auto in = random_inputs(4, 6);
  auto training_noise = draw_training_noise(model->config, 4, 6, rng);
  auto out = model->forward_train(in.poses, in.labels, false, training_noise);
  auto flat = in.poses.reshape({4, 6, 72});
  auto c1 = frame_conditions(in.labels, 12, 6).select(1, 0);
  auto q = model->initial_encoder->forward(torch::cat({flat.select(1, 0), c1}, -1)).chunk(2, -1);
  auto expected = gaussian_kl(q[0], q[1], model->initial_prior_mu.index_select(0, in.labels),
                              model->initial_prior_logvar.index_select(0, in.labels)).mean();
  EXPECT_NEAR(out.kld_f.item<double>(), expected.item<double>(), 1e-5 * expected.item<double>());
}

// initial_prior_components > 1: each action's prior is a mixture. Sampling picks a component by
// its weight; training's kld_f is the one-sample estimate log q(z_f) - log p(z_f | c).
TEST(InitialFrame, MixturePriorSamplesComponentsByWeightAndScoresTheDrawnLatent) {
  torch::manual_seed(0);
  ModelConfig config = model_preset("proposed-plus");
  config.initial_prior_components = 3;
  MotionGenerator model(config, humanact12_skeleton());
  EXPECT_EQ(model->initial_prior_mu.sizes(), (std::vector<int64_t>{36, 30}));
  EXPECT_EQ(model->initial_prior_log_weights.sizes(), (std::vector<int64_t>{12, 3}));
  EXPECT_GT(model->initial_prior_mu.abs().sum().item<double>(), 0.0);  // components start apart
  {
    torch::NoGradGuard no_grad;
    model->initial_prior_mu.copy_(torch::randn({36, 30}) * 2.0);
    model->initial_prior_logvar.fill_(-40.0);  // a draw is its component's mean
    model->initial_prior_log_weights[3].copy_(torch::tensor({0.7, 0.2, 0.1}).log());
    auto labels = torch::full({4000}, 3, torch::kLong);
    auto rng = at::detail::createCPUGenerator(2);
    auto noise = draw_sample_noise(4000, 1, 30, rng, 3);
    ASSERT_TRUE(noise.component.defined());
    auto z = model->initial_latent(labels, noise);                                      // (4000, 30)
    auto distance = (z.unsqueeze(1) - model->initial_prior_mu.narrow(0, 9, 3).unsqueeze(0)).abs().amax(-1);  // (4000, 3)
    auto [nearest, component] = distance.min(1);
    EXPECT_LT(nearest.max().item<float>(), 1e-4);  // every draw is one of action 3's components
    auto share = torch::bincount(component, {}, 3).to(torch::kFloat64) / 4000.0;
    EXPECT_TRUE(torch::allclose(share, torch::tensor({0.7, 0.2, 0.1}, torch::kFloat64), 0, 0.03)) << share;
    noise.component = torch::Tensor();
    EXPECT_ERROR_CONTAINING(model->initial_latent(labels, noise), "component");
    model->initial_prior_logvar.fill_(0.3);
  }
  auto in = random_inputs(4, 6);
  auto rng = at::detail::createCPUGenerator(5);
  auto training_noise = draw_training_noise(model->config, 4, 6, rng);
  auto out = model->forward_train(in.poses, in.labels, false, training_noise);
  torch::Tensor expected;
  {
    torch::NoGradGuard no_grad;
    auto c1 = frame_conditions(in.labels, 12, 6).select(1, 0);
    auto q = model->initial_encoder->forward(torch::cat({in.poses.reshape({4, 6, 72}).select(1, 0), c1}, -1)).chunk(2, -1);
    auto z = q[0] + (0.5 * q[1]).exp() * training_noise.initial;
    std::vector<double> terms;
    for (int b = 0; b < 4; ++b) {
      const int64_t label = in.labels[b].item<int64_t>();
      auto weights = torch::softmax(model->initial_prior_log_weights[label], 0);
      double density = 0;
      for (int m = 0; m < 3; ++m)
        density += weights[m].item<double>() *
                   std::exp(gaussian_log_density(z[b], model->initial_prior_mu[label * 3 + m],
                                                 model->initial_prior_logvar[label * 3 + m]).item<double>());
      terms.push_back(gaussian_log_density(z[b], q[0][b], q[1][b]).item<double>() - std::log(density));
    }
    expected = torch::tensor(terms).mean();
  }
  EXPECT_NEAR(out.kld_f.item<double>(), expected.item<double>(), 1e-3 * std::abs(expected.item<double>()) + 1e-3);
  out.kld_f.backward();
  ASSERT_TRUE(model->initial_prior_log_weights.grad().defined());
  EXPECT_GT(model->initial_prior_log_weights.grad().abs().sum().item<double>(), 0.0);

  ModelConfig standard = model_preset("proposed");
  standard.initial_prior_components = 2;
  EXPECT_ERROR_CONTAINING(model_config_from_json(to_json(standard), "test"), "initial_prior_components");
  config.initial_prior_components = 0;
  EXPECT_ERROR_CONTAINING(model_config_from_json(to_json(config), "test"), "initial_prior_components");
}

// initial_encoder_input "sequence" is E_f(P, c_1): z_f's posterior depends on later frames of the
// crop, which the first-frame encoder never sees.
TEST(InitialFrame, SequenceEncoderSeesTheWholeCrop) {
  auto in = random_inputs(2, 8);
  auto moved = in.poses.clone();
  moved.select(1, 7).add_(0.3);  // only the last frame changes
  auto rng = at::detail::createCPUGenerator(5);
  auto noise = draw_training_noise(variant_config("sequence-encoder"), 2, 8, rng);
  torch::NoGradGuard no_grad;
  for (const std::string name : {"proposed-plus", "sequence-encoder"}) {
    torch::manual_seed(0);
    MotionGenerator model(variant_config(name), humanact12_skeleton());
    const double before = model->forward_train(in.poses, in.labels, false, noise).kld_f.item<double>();
    const double after = model->forward_train(moved, in.labels, false, noise).kld_f.item<double>();
    if (name == "sequence-encoder") {
      EXPECT_GT(std::abs(after - before), 1e-6 * std::abs(before)) << name;
    } else {
      EXPECT_EQ(after, before) << name;
    }
  }
}

TEST(InitialFrame, OptionsAreCheckedWhereTheConfigIsRead) {
  auto config = to_json(model_preset("proposed"));
  config["initial_prior"] = "per-class";
  EXPECT_ERROR_CONTAINING(model_config_from_json(config, "x.json"),
                          "x.json: model config key 'initial_prior' must be \"standard\" or \"class\"");
  config = to_json(model_preset("proposed"));
  config["initial_encoder_input"] = "clip";
  EXPECT_ERROR_CONTAINING(model_config_from_json(config, "x.json"), "x.json: model config key 'initial_encoder_input'");
  config = to_json(model_preset("gcn"));
  config["initial_prior"] = "class";
  EXPECT_ERROR_CONTAINING(model_config_from_json(config, "x.json"), "need the initial-frame VAE");
  // Checkpoints saved before the options existed read as the paper's model.
  config = to_json(model_preset("proposed"));
  config.erase("initial_prior");
  config.erase("initial_encoder_input");
  EXPECT_EQ(to_json(model_config_from_json(config, "old.json")), to_json(model_preset("proposed")));
}

TEST(KL, MatchesTheClosedForm) {
  // KL(N(1, 1) || N(0, 1)) = 1/2 per dimension.
  auto ones = torch::ones({2, 3}), zeros = torch::zeros({2, 3});
  EXPECT_NEAR(gaussian_kl(ones, zeros, zeros, zeros)[0].item<double>(), 1.5, 1e-6);
  // KL(N(0, 2) || N(1, 4)) = 1/2 log(4/2) + (2 + 1) / (2 * 4) - 1/2.
  const double expected = 0.5 * std::log(2.0) + 3.0 / 8.0 - 0.5;
  auto kl = gaussian_kl(torch::zeros({1}), torch::full({1}, std::log(2.0)), torch::ones({1}), torch::full({1}, std::log(4.0)));
  EXPECT_NEAR(kl.item<double>(), expected, 1e-6);
  // The initial-frame KL is the same divergence against N(0, I).
  auto mu = torch::tensor({0.5, -1.0, 2.0}), logvar = torch::tensor({0.1, -0.3, 0.7});
  EXPECT_NEAR(standard_normal_kl(mu, logvar).item<double>(),
              gaussian_kl(mu, logvar, torch::zeros({3}), torch::zeros({3})).item<double>(), 1e-6);
  double by_hand = 0;
  for (int j = 0; j < 3; ++j) {
    const double m = mu[j].item<double>(), lv = logvar[j].item<double>();
    by_hand += -0.5 * (1 + lv - m * m - std::exp(lv));
  }
  EXPECT_NEAR(standard_normal_kl(mu, logvar).item<double>(), by_hand, 1e-6);
  EXPECT_NEAR(standard_normal_kl(torch::zeros({5}), torch::zeros({5})).item<double>(), 0.0, 1e-9);
}

TEST(Conditions, OneHotPlusRelativeTime) {
  auto c = frame_conditions(torch::tensor({2, 0}, torch::kLong), 12, 5);
  EXPECT_EQ(c.sizes(), (std::vector<int64_t>{2, 5, 13}));
  EXPECT_EQ(c[0][3][2].item<float>(), 1.0f);
  EXPECT_EQ(c[0][3].narrow(0, 0, 12).sum().item<float>(), 1.0f);
  EXPECT_FLOAT_EQ(c[1][0][12].item<float>(), 0.0f);
  EXPECT_FLOAT_EQ(c[1][2][12].item<float>(), 0.5f);
  EXPECT_FLOAT_EQ(c[1][4][12].item<float>(), 1.0f);
  // Without the action: no one-hot, the same time counter.
  auto none = frame_conditions(torch::tensor({kNoAction, int64_t{2}}, torch::kLong), 12, 5);
  EXPECT_EQ(none[0].narrow(-1, 0, 12).abs().sum().item<float>(), 0.0f);
  EXPECT_TRUE(torch::equal(none[0].select(-1, 12), c[1].select(-1, 12)));
  EXPECT_TRUE(torch::equal(none[1], c[0]));
}

// Classifier-free guidance at scale s: every frame's prior and decoded pose are u + s (c - u) of
// the branches without (u) and with (c) the action, and the guided pose is fed back to both.
TEST(Guidance, ScaleZeroIsTheModelWithoutItsActionAndTheFirstFrameExtrapolatesTheTwo) {
  for (const std::string preset : {"proposed-plus", "a2m"}) {
    torch::manual_seed(6);
    MotionGenerator model(model_preset(preset), humanact12_skeleton());
    model->eval();
    torch::NoGradGuard no_grad;
    auto labels = torch::tensor({3, 7, 10}, torch::kLong);
    auto rng = at::detail::createCPUGenerator(2);
    auto noise = draw_sample_noise(3, 8, 30, rng);
    noise.initial_latent = torch::randn({3, 30}, rng);  // one z_f for every call, whatever the label
    const auto with_action = model->sample(labels, noise);
    const auto without_action = model->sample(torch::full({3}, kNoAction, torch::kLong), noise);
    EXPECT_TRUE(torch::allclose(model->sample(labels, noise, {}, PrefixReading::own_poses, 0, 0.0), without_action,
                                1e-4, 1e-5))
        << preset;
    EXPECT_TRUE(torch::equal(model->sample(labels, noise, {}, PrefixReading::own_poses, 0, 1.0), with_action)) << preset;
    const double scale = 2.5;
    const auto guided = model->sample(labels, noise, {}, PrefixReading::own_poses, 0, scale);
    // Frame 0: both branches decode the same previous pose and z_f (a2m: draw the same z_1 from
    // the guided prior), so it is the two unguided samples' extrapolation...
    const auto first = without_action.select(1, 0) + scale * (with_action.select(1, 0) - without_action.select(1, 0));
    if (preset == "proposed-plus") EXPECT_TRUE(torch::allclose(guided.select(1, 0), first, 1e-4, 1e-5)) << preset;
    // ...and later frames are not: they follow the guided poses fed back (by far less than the
    // branches differ in an untrained a2m, but well above the 1e-5 of float rounding).
    const auto later = without_action.select(1, 5) + scale * (with_action.select(1, 5) - without_action.select(1, 5));
    EXPECT_GT((guided.select(1, 5) - later).abs().max().item<double>(), 1e-4) << preset;
    EXPECT_GT((guided - with_action).abs().max().item<double>(), 1e-3) << preset;
  }
}

TEST(MSGCN, HumanAct12GraphAndHopCounts) {
  const Skeleton& skeleton = humanact12_skeleton();
  const auto hops = hop_distances(skeleton);
  int edges = 0;
  for (int i = 0; i < 24; ++i)
    for (int j = i + 1; j < 24; ++j) edges += hops[i][j] == 1;
  EXPECT_EQ(edges, 23);
  // Independent check: Floyd-Warshall over the parent array.
  std::vector<std::vector<int>> d(24, std::vector<int>(24, 1000));
  for (int j = 0; j < 24; ++j) d[j][j] = 0;
  for (int j = 1; j < 24; ++j) d[j][skeleton.parents[j]] = d[skeleton.parents[j]][j] = 1;
  for (int k = 0; k < 24; ++k)
    for (int i = 0; i < 24; ++i)
      for (int j = 0; j < 24; ++j) d[i][j] = std::min(d[i][j], d[i][k] + d[k][j]);
  EXPECT_EQ(hops, d);
  EXPECT_EQ(hops[10][11], 8);  // left foot to right foot through the pelvis
  EXPECT_EQ(hops[22][23], 10);
}

TEST(MSGCN, AdjacencyScalesAreNormalisedHopMasks) {
  const auto hops = hop_distances(humanact12_skeleton());
  auto a = multiscale_adjacency(humanact12_skeleton(), 4);
  EXPECT_EQ(a.sizes(), (std::vector<int64_t>{4, 24, 24}));
  EXPECT_TRUE(torch::allclose(a[0], torch::eye(24)));  // scale 0: self only
  for (int k = 1; k < 4; ++k)
    for (int i = 0; i < 24; ++i)
      for (int j = 0; j < 24; ++j) {
        const bool linked = i == j || hops[i][j] == k;
        EXPECT_EQ(a[k][i][j].item<float>() > 0, linked) << k << " " << i << " " << j;
      }
  // Symmetric normalisation: D^-1/2 A D^-1/2 is symmetric, and its largest eigenvalue is 1.
  EXPECT_TRUE(torch::allclose(a[2], a[2].t()));
  EXPECT_NEAR(torch::linalg_eigvalsh(a[1], "L").max().item<float>(), 1.0, 1e-5);
}

TEST(MSGCN, DenseFormEqualsTheLiteralOneAndTheMaskLearns) {
  for (const int wide : {16, 64}) {
    torch::manual_seed(4);
    MSGCN layer(humanact12_skeleton(), wide / 2, wide, 4);
    {
      torch::NoGradGuard no_grad;
      layer->residual_mask.normal_(0, 0.1);  // make the mask matter
    }
    EXPECT_EQ(layer->dense_is_faster(), wide == 16);  // the generator's size, not the recognizer's widest
    auto x = torch::randn({5, 7, 24, wide / 2});  // any leading dimensions
    auto dense = layer->forward(x, layer->joint_mixing_matrix()), by_scale = layer->forward_by_scale(x);
    EXPECT_EQ(dense.sizes(), (std::vector<int64_t>{5, 7, 24, wide}));
    EXPECT_TRUE(torch::allclose(dense, by_scale, 1e-4, 1e-5)) << wide;
    EXPECT_TRUE(torch::allclose(layer->forward(x), by_scale, 1e-4, 1e-5)) << wide;
  }
  torch::manual_seed(4);
  MSGCN layer(humanact12_skeleton(), 16, 16, 4);
  auto x = torch::randn({5, 24, 16});
  EXPECT_TRUE(layer->residual_mask.requires_grad());
  layer->forward(x).pow(2).sum().backward();
  EXPECT_GT(layer->residual_mask.grad().abs().sum().item<double>(), 0.0);
  EXPECT_EQ(layer->adjacency.requires_grad(), false);
}

TEST(PerJointLinear, EachJointHasItsOwnWeights) {
  torch::manual_seed(5);
  PerJointLinear linear(24, 16, 3);
  auto x = torch::randn({7, 24, 16}).requires_grad_(true);
  auto y = linear->forward(x);
  for (int j : {0, 5, 23}) {
    auto expected = torch::matmul(x.select(1, j), linear->weight[j]) + linear->bias[j];
    EXPECT_TRUE(torch::allclose(y.select(1, j), expected, 1e-5, 1e-6)) << j;
  }
  // The block-diagonal GEMM's gradients are those of the per-joint products.
  auto upstream = torch::randn({7, 24, 3});
  const auto ours = torch::autograd::grad({(y * upstream).sum()}, {x, linear->weight, linear->bias});
  auto literal = torch::matmul(x.unsqueeze(-2), linear->weight).squeeze(-2) + linear->bias;  // (7, 24, 3)
  const auto expected = torch::autograd::grad({(literal * upstream).sum()}, {x, linear->weight, linear->bias});
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(torch::allclose(ours[i], expected[i], 1e-5, 1e-5)) << i;
}

TEST(Config, PresetsAndTrainingConfigRoundTripThroughJson) {
  for (const auto& name : model_preset_names()) {
    const ModelConfig config = model_preset(name);
    const ModelConfig back = model_config_from_json(nlohmann::json::parse(to_json(config).dump()), "x");
    EXPECT_EQ(to_json(back), to_json(config)) << name;
  }
  TrainConfig train;
  train.learning_rate = 1e-3;
  train.seed = 42;
  const TrainConfig back = train_config_from_json(to_json(train), "x");
  EXPECT_EQ(back.learning_rate, 1e-3);
  EXPECT_EQ(back.seed, 42u);
  // The config idiom: a missing key keeps its default, an unknown one is an error naming it.
  auto partial = to_json(model_preset("gcn"));
  partial.erase("gcn_scales");
  EXPECT_EQ(model_config_from_json(partial, "partial.json").gcn_scales, ModelConfig{}.gcn_scales);
  auto typo = to_json(model_preset("gcn"));
  typo["gcn_scale"] = 3;
  EXPECT_ERROR_CONTAINING(model_config_from_json(typo, "typo.json"), "typo.json: unknown model config key 'gcn_scale'");
  EXPECT_THROW(model_preset("transformer"), Error);
  // The presets differ exactly in the paper's two changes.
  EXPECT_FALSE(model_preset("a2m").initial_frame_vae || model_preset("a2m").gcn_decoder);
  EXPECT_TRUE(model_preset("init").initial_frame_vae && !model_preset("init").gcn_decoder);
  EXPECT_TRUE(!model_preset("gcn").initial_frame_vae && model_preset("gcn").gcn_decoder);
  EXPECT_TRUE(model_preset("proposed").initial_frame_vae && model_preset("proposed").gcn_decoder);
}

TEST(Config, PresetFilesAreTheFourVariantsOnTheDefaults) {
  // configs/*.json set exactly the flags of the paper's two changes (and the name); every other
  // field is the struct's default, as the presets were before they became files. proposed-plus
  // is the paper's proposed plus this project's class prior for z_f and the
  // weights' moving average; proposed-plus-guided is that with 256 GRU units, trained with
  // condition dropout and sampled with guidance.
  std::vector<std::string> names = model_preset_names();
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"a2m", "gcn", "init", "proposed", "proposed-plus", "proposed-plus-guided"}));
  for (const auto& name : model_preset_names()) {
    const bool guided = name == "proposed-plus-guided", plus = name == "proposed-plus" || guided;
    ModelConfig expected;
    expected.variant = name;
    expected.initial_frame_vae = expected.learnable_initial_hidden = name == "init" || name == "proposed" || plus;
    expected.gcn_decoder = name == "gcn" || name == "proposed" || plus;
    if (plus) expected.initial_prior = "class";
    if (guided) expected.hidden_size = 256;
    EXPECT_EQ(to_json(model_preset(name)), to_json(expected)) << name;
    const GeneratorConfigs resolved = resolve_generator_configs(name, "", {});
    TrainConfig expected_training;
    if (plus) expected_training.weight_average_decay = 0.999;
    if (guided) expected_training.condition_dropout = 0.1;
    EXPECT_EQ(to_json(resolved.training), to_json(expected_training)) << name;
    EXPECT_EQ(resolved.sampling.guidance, guided ? 1.5 : 1.0) << name;
  }
}

// A config's sampling section is how its runs sample by default; guidance needs condition dropout.
TEST(Config, ASamplingSectionNeedsTheTrainingGuidanceNeeds) {
  EXPECT_EQ(resolve_generator_configs("proposed-plus-guided", "", {"sampling.guidance=2"}).sampling.guidance, 2.0);
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("proposed-plus", "", {"sampling.guidance=1.5"}),
                          "preset proposed-plus with --set: sampling.guidance 1.5 needs a model trained with "
                          "training.condition_dropout above 0");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("proposed-plus-guided", "", {"training.condition_dropout=0"}),
                          "sampling.guidance 1.5 needs");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("proposed-plus", "", {"sampling.scale=2"}),
                          "unknown sampling config key 'scale'");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("proposed-plus-guided", "", {"sampling.guidance=11"}),
                          "guidance");
}

TEST(Config, OneIdiomForEveryKey) {
  // Integers fit floating fields; the other way round, strings for numbers, negative seeds and
  // wrong element types are errors naming the key.
  EXPECT_EQ(train_config_from_json({{"learning_rate", 1}}, "a.json").learning_rate, 1.0);
  EXPECT_ERROR_CONTAINING(train_config_from_json({{"batch_size", 12.5}}, "a.json"),
                    "a.json: training config key 'batch_size' must be like 128, got 12.5");
  EXPECT_ERROR_CONTAINING(train_config_from_json({{"frames", "60"}}, "a.json"), "a.json: training config key 'frames'");
  EXPECT_ERROR_CONTAINING(train_config_from_json({{"seed", -1}}, "a.json"), "a.json: training config key 'seed'");
  EXPECT_ERROR_CONTAINING(train_config_from_json({{"lamda_kld", 0.01}}, "a.json"),
                    "a.json: unknown training config key 'lamda_kld'");
  EXPECT_ERROR_CONTAINING(recognizer_config_from_json({{"channels", {"a"}}}, "r.json"), "r.json: bad recognizer config");
  EXPECT_ERROR_CONTAINING(train_config_from_json(nlohmann::json::array(), "a.json"), "a.json: training config must be a JSON object");
}

TEST(Config, SetOverridesApplyInOrder) {
  const GeneratorConfigs configs = resolve_generator_configs(
      "proposed", "", {"training.frames=100", "training.lambda_kld=0.01", "model.hidden_size=64",
                       "training.precision=bf16", "training.frames=90", "model.gcn_decoder=false",
                       "model.variant=proposed-without-gcn"});
  EXPECT_EQ(configs.training.frames, 90);
  EXPECT_EQ(configs.training.lambda_kld, 0.01);
  EXPECT_EQ(configs.training.precision, "bf16");
  EXPECT_EQ(configs.model.hidden_size, 64);
  EXPECT_FALSE(configs.model.gcn_decoder);
  EXPECT_TRUE(configs.model.initial_frame_vae);
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("a2m", "", {"model.hiden_size=64"}),
                    "--set model.hiden_size=64: unknown model config key 'hiden_size'");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("a2m", "", {"optimizer.lr=1"}),
                    "--set optimizer.lr=1: unknown config section 'optimizer'");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("a2m", "", {"frames=100"}), "--set frames=100: expected model.KEY=VALUE");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("a2m", "", {"training.frames=sixty"}),
                    "preset a2m with --set: training config key 'frames' must be like 60, got \"sixty\"");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("", "", {}), "give exactly one of --preset and --config");
  // Sizes no model could have, or none could fit, are refused naming the key and the value.
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("a2m", "", {"model.latent_size=0"}),
                          "model config key 'latent_size' must be in [1, 1024], got 0");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("proposed", "", {"model.hidden_size=0"}),
                          "model config key 'hidden_size' must be in [1, 4096], got 0");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("gcn", "", {"model.hidden_size=100000000"}),
                          "model config key 'hidden_size' must be in [1, 4096], got 100000000");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("gcn", "", {"model.gcn_layers=-2"}),
                          "model config key 'gcn_layers' must be in [1, 16], got -2");
}

TEST(Config, ConfigFilesAreReadStrictly) {
  const std::string good = test::temp_path("config_good.json"), bad = test::temp_path("config_bad.json"),
                    broken = test::temp_path("config_broken.json");
  write_text_atomically(good, R"({"description": "x", "model": {"variant": "gcn", "gcn_decoder": true}, "training": {"frames": 100}})");
  write_text_atomically(bad, R"({"model": {}, "optimiser": {}})");
  write_text_atomically(broken, R"({"model": {)");
  const GeneratorConfigs configs = resolve_generator_configs("", good, {"training.batch_size=16"});
  EXPECT_TRUE(configs.model.gcn_decoder);
  EXPECT_EQ(configs.model.variant, "gcn");
  EXPECT_EQ(configs.training.frames, 100);
  EXPECT_EQ(configs.training.batch_size, 16);
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("", bad, {}), bad + ": unknown config section 'optimiser'");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("", broken, {}), broken + ": not valid JSON");
  // A checkpoint says what it is: a preset's name needs the preset's architecture, and any other
  // name must start with the preset it derives from.
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("", good, {"model.variant=a2m"}),
                          "variant \"a2m\" has gcn_decoder false, not true (name a changed architecture a2m-SOMETHING)");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("a2m", "", {"model.variant=proposd"}),
                          "model config key 'variant' is \"proposd\": not a preset");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("proposed", "", {"model.initial_prior=class"}),
                          "variant \"proposed\" has initial_prior \"standard\", not \"class\"");
  EXPECT_EQ(resolve_generator_configs("proposed", "", {"model.initial_prior=class", "model.variant=proposed-class"})
                .model.variant,
            "proposed-class");
  EXPECT_ERROR_CONTAINING(resolve_generator_configs("a2m", good, {}), "give exactly one of --preset and --config");
}

// The oneDNN products compute what libtorch's ops compute, up to fp32 rounding, without autograd...
TEST(DenseKernels, MatchLibtorchWithoutGradients) {
  torch::manual_seed(4);
  const auto input = torch::randn({37, 5, 48}), weight = torch::randn({40, 48}), bias = torch::randn({40});
  const auto matrix = torch::randn({48, 40}), hidden = torch::randn({37, 32});
  const auto w_ih = torch::randn({96, 48}), w_hh = torch::randn({96, 32}), b_ih = torch::randn({96}),
             b_hh = torch::randn({96});
  const auto flat = input.reshape({-1, 48});
  torch::NoGradGuard no_grad;
  EXPECT_TRUE(torch::allclose(dense_linear(input, weight, bias), torch::linear(input, weight, bias), 1e-5, 1e-4));
  EXPECT_TRUE(torch::allclose(dense_linear(input, weight, torch::Tensor()), torch::linear(input, weight), 1e-5, 1e-4));
  EXPECT_TRUE(torch::allclose(dense_addmm(bias, flat, matrix), torch::addmm(bias, flat, matrix), 1e-5, 1e-4));
  // A transposed (non-contiguous) operand is read correctly.
  const auto transposed = torch::randn({40, 48}).t();
  EXPECT_TRUE(torch::allclose(dense_addmm(bias, flat, transposed), torch::addmm(bias, flat, transposed), 1e-5, 1e-4));
  const auto x = input.select(1, 0);
  EXPECT_TRUE(torch::allclose(gru_cell_from_gates(dense_linear(x, w_ih, b_ih), hidden, w_hh, b_hh),
                              at::gru_cell(x, hidden, w_ih, w_hh, b_ih, b_hh), 1e-5, 1e-5));
  // One row: the output is a fresh buffer, and the bias is left as it was.
  const auto bias_before = bias.clone();
  const auto row = flat.narrow(0, 0, 1);
  EXPECT_TRUE(torch::allclose(dense_linear(row, weight, bias), torch::linear(row, weight, bias), 1e-5, 1e-4));
  EXPECT_TRUE(torch::allclose(dense_addmm(bias, row, matrix), torch::addmm(bias, row, matrix), 1e-5, 1e-4));
  EXPECT_TRUE(torch::equal(bias, bias_before));
  // An empty batch stays empty.
  EXPECT_EQ(dense_linear(torch::zeros({0, 48}), weight, bias).sizes(), (std::vector<int64_t>{0, 40}));
}

namespace {

// Why this CPU cannot run the bf16 GEMMs (the refusal `--precision bf16` would print), or "" where it can.
std::string bf16_unavailable() {
  try {
    gemm_precision_from_name("bf16", "test");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// Leaf copies of `tensors` that want gradients.
std::vector<torch::Tensor> leaves(const std::vector<torch::Tensor>& tensors) {
  std::vector<torch::Tensor> copies;
  for (const auto& tensor : tensors) copies.push_back(tensor.detach().clone().requires_grad_(true));
  return copies;
}

// Backpropagates a fixed random upstream gradient through `output`; returns the inputs' gradients.
std::vector<torch::Tensor> gradients(const torch::Tensor& output, const std::vector<torch::Tensor>& inputs) {
  torch::manual_seed(11);
  const auto upstream = torch::randn(output.sizes());
  return torch::autograd::grad({output}, inputs, {upstream});
}

// `out` of `ours` and its gradients are `expected`'s of `theirs` within 1e-5 of each tensor's
// largest entry: float rounding, where an element-wise bound would measure cancellation.
void expect_same_within_rounding(const torch::Tensor& out, const std::vector<torch::Tensor>& ours,
                                 const torch::Tensor& expected, const std::vector<torch::Tensor>& theirs) {
  ASSERT_EQ(out.sizes(), expected.sizes());
  EXPECT_LE((out - expected).abs().max().item<double>(), 1e-5 * expected.abs().max().item<double>());
  const auto ours_gradients = gradients(out, ours), their_gradients = gradients(expected, theirs);
  for (size_t i = 0; i < ours.size(); ++i) {
    const double scale = their_gradients[i].abs().max().item<double>();
    EXPECT_LE((ours_gradients[i] - their_gradients[i]).abs().max().item<double>(), 1e-5 * scale) << "input " << i;
  }
}

void expect_close(const std::vector<torch::Tensor>& actual, const std::vector<torch::Tensor>& expected, double rtol,
                  double atol) {
  ASSERT_EQ(actual.size(), expected.size());
  for (size_t i = 0; i < actual.size(); ++i) {
    ASSERT_EQ(actual[i].sizes(), expected[i].sizes()) << "input " << i;
    EXPECT_TRUE(torch::allclose(actual[i], expected[i], rtol, atol))
        << "input " << i << ": max |difference| " << (actual[i] - expected[i]).abs().max().item<double>();
  }
}

}  // namespace

// ...and their written-out backward passes give libtorch's autograd gradients for every input:
// the Linear, the GCN's mixing product, one GRU cell and a whole GRU layer (with its initial state).
TEST(DenseKernels, GradientsMatchLibtorchAutograd) {
  torch::manual_seed(5);
  const int64_t frames = 7, batch = 9, in = 20, h = 16;
  {
    auto ours = leaves({torch::randn({batch, 3, in}), torch::randn({h, in}), torch::randn({h})});
    auto theirs = leaves(ours);
    auto out = dense_linear(ours[0], ours[1], ours[2]);
    auto expected = torch::linear(theirs[0], theirs[1], theirs[2]);
    EXPECT_TRUE(torch::allclose(out, expected, 1e-5, 1e-4));
    expect_close(gradients(out, ours), gradients(expected, theirs), 1e-5, 1e-4);
  }
  {
    auto ours = leaves({torch::randn({h}), torch::randn({batch, in}), torch::randn({in, h})});
    auto theirs = leaves(ours);
    expect_close(gradients(dense_addmm(ours[0], ours[1], ours[2]), ours),
                 gradients(torch::addmm(theirs[0], theirs[1], theirs[2]), theirs), 1e-5, 1e-4);
  }
  const auto make_gru = [&] {
    return leaves({torch::randn({batch, in}), torch::randn({batch, h}), torch::randn({3 * h, in}) * 0.3,
                   torch::randn({3 * h, h}) * 0.3, torch::randn({3 * h}), torch::randn({3 * h})});
  };
  {
    auto ours = make_gru();  // x, h, w_ih, w_hh, b_ih, b_hh
    auto theirs = leaves(ours);
    auto out = gru_cell_from_gates(dense_linear(ours[0], ours[2], ours[4]), ours[1], ours[3], ours[5]);
    auto expected = at::gru_cell(theirs[0], theirs[1], theirs[2], theirs[3], theirs[4], theirs[5]);
    EXPECT_TRUE(torch::allclose(out, expected, 1e-5, 1e-5));
    expect_close(gradients(out, ours), gradients(expected, theirs), 1e-4, 1e-4);
  }
  {
    auto ours = make_gru();
    ours[0] = torch::randn({frames, batch, in}).requires_grad_(true);
    auto theirs = leaves(ours);
    auto out = gru_layer_from_gates(dense_linear(ours[0], ours[2], ours[4]), ours[1], ours[3], ours[5]);
    auto expected = std::get<0>(at::gru(theirs[0], theirs[1].unsqueeze(0), {theirs[2], theirs[3], theirs[4], theirs[5]},
                                        true, 1, 0.0, true, false, false));
    EXPECT_TRUE(torch::allclose(out, expected, 1e-5, 1e-5));
    expect_close(gradients(out, ours), gradients(expected, theirs), 1e-4, 1e-4);
  }
}

// The fused gate pass (AVX-512 CPUs) computes what libtorch's elementwise ops compute, forward and
// backward, for one cell and a whole layer, in fp32 and with bf16 GEMM operands (where the pass
// writes d gh rounded to bf16 itself); H = 20 is not a multiple of the 16 lanes, so the masked tail
// runs too, and B = 40 puts the bias gradient's rows in a full block of 32 and a partial one.
TEST(DenseKernels, FusedGatesMatchLibtorchOps) {
  if (!fused_gates_available()) GTEST_SKIP() << "no AVX-512 (or no libmvec): the gates always run as libtorch's ops";
  std::vector<GemmPrecision> precisions{GemmPrecision::fp32};
  if (bf16_unavailable().empty()) precisions.push_back(GemmPrecision::bf16);
  torch::manual_seed(8);
  const int64_t frames = 7, batch = 40, in = 12, h = 20;
  // x (T, B, in), h0 (B, H), w_ih, w_hh, b_ih, b_hh
  const auto inputs = leaves({torch::randn({frames, batch, in}), torch::randn({batch, h}),
                              torch::randn({3 * h, in}) * 0.4, torch::randn({3 * h, h}) * 0.4, torch::randn({3 * h}),
                              torch::randn({3 * h})});
  const auto run = [&](bool fused, bool whole_layer) {
    FusedPassesScope scope(fused);
    auto copies = leaves(inputs);
    auto gates = dense_linear(copies[0], copies[2], copies[4]);  // (T, B, 3H)
    auto out = whole_layer ? gru_layer_from_gates(gates, copies[1], copies[3], copies[5])
                           : gru_cell_from_gates(gates[0], copies[1], copies[3], copies[5]);
    std::vector<torch::Tensor> result{out.detach()};
    for (auto& g : gradients(out, copies)) result.push_back(g);
    return result;
  };
  for (const auto precision : precisions) {
    GemmPrecisionScope precision_scope(precision);
    // fp32 rounding only: within 1e-5 of each tensor's largest entry (gradients of the weights are
    // sums over frames and rows, so an element-wise relative bound would measure cancellation).
    // In bf16 the two routes' float d gh can round to neighbouring bf16 values (2^-8 apart).
    const double tolerance = precision == GemmPrecision::bf16 ? 1e-2 : 1e-5;
    for (const bool whole_layer : {false, true}) {
      SCOPED_TRACE(std::string(whole_layer ? "layer" : "cell") + (precision == GemmPrecision::bf16 ? ", bf16" : ", fp32"));
      const auto fused = run(true, whole_layer), libtorch = run(false, whole_layer);
      bool any_difference = false;
      for (size_t i = 0; i < fused.size(); ++i) {
        ASSERT_EQ(fused[i].sizes(), libtorch[i].sizes()) << "output " << i;
        const double scale = libtorch[i].abs().max().item<double>();
        const double difference = (fused[i] - libtorch[i]).abs().max().item<double>();
        EXPECT_LE(difference, tolerance * scale) << "output " << i << " (0: the states; then the inputs' gradients)";
        any_difference |= difference > 0.0;
      }
      // Different exp and tanh kernels round differently somewhere: equal bits would mean the
      // fused pass did not run.
      EXPECT_TRUE(any_difference);
    }
  }
}

// The fused pass splits a frame's rows between threads in whole blocks of the bias gradient's
// rows, so a GRU layer's and a cell's gradients (the bias's sums included) are the same bits at
// one thread and at two.
TEST(DenseKernels, GruGradientsAreTheSameAtOneAndTwoThreads) {
  if (!fused_gates_available()) GTEST_SKIP() << "no AVX-512 (or no libmvec): the gates always run as libtorch's ops";
  torch::manual_seed(13);
  const int64_t frames = 6, batch = 100, in = 12, h = 24;
  const auto inputs = leaves({torch::randn({frames, batch, in}), torch::randn({batch, h}),
                              torch::randn({3 * h, in}) * 0.4, torch::randn({3 * h, h}) * 0.4, torch::randn({3 * h}),
                              torch::randn({3 * h})});
  const auto run = [&](bool whole_layer) {
    auto copies = leaves(inputs);
    auto gates = dense_linear(copies[0], copies[2], copies[4]);
    auto out = whole_layer ? gru_layer_from_gates(gates, copies[1], copies[3], copies[5])
                           : gru_cell_from_gates(gates[0], copies[1], copies[3], copies[5]);
    return gradients(out, copies);
  };
  const int threads_before = at::get_num_threads();
  for (const bool whole_layer : {false, true}) {
    SCOPED_TRACE(whole_layer ? "layer" : "cell");
    at::set_num_threads(1);
    const auto one = run(whole_layer);
    at::set_num_threads(2);
    const auto two = run(whole_layer);
    for (size_t i = 0; i < one.size(); ++i) EXPECT_TRUE(torch::equal(one[i], two[i])) << "input " << i;
  }
  at::set_num_threads(threads_before);
}

namespace {
// A frame loop whose weights (a Linear's, a GCN-style matrix and a GRU cell's recurrent weight)
// each enter a product every frame, run inside a SharedWeightGradients scope or not.
struct FrameLoop {
  torch::Tensor outputs;                               // (T, B, H)
  std::vector<torch::Tensor> gradients;                // one per input
  std::vector<SharedWeightGradients::Entry> entries;   // the scope's, where there was one
};
// inputs: x0 (B, H), a Linear's weight and bias, a matrix (H, H), w_ih, w_hh, b_ih, b_hh
std::vector<torch::Tensor> frame_loop_inputs(int64_t batch, int64_t h) {
  return leaves({torch::randn({batch, h}), torch::randn({3 * h, h}) * 0.3, torch::randn({3 * h}),
                 torch::randn({h, h}) * 0.3, torch::randn({3 * h, h}) * 0.3, torch::randn({3 * h, h}) * 0.3,
                 torch::randn({3 * h}), torch::randn({3 * h})});
}
FrameLoop run_frame_loop(const std::vector<torch::Tensor>& inputs, bool shared, int64_t frames = 6) {
  auto copies = leaves(inputs);
  std::optional<SharedWeightGradients> scope;
  if (shared) scope.emplace();
  const int64_t batch = inputs[0].size(0), h = inputs[0].size(1);
  auto matrix = copies[3] * 1.0;  // not a leaf, as the GCN's mixing matrices are not
  auto x = copies[0], hidden = torch::zeros({batch, h});
  std::vector<torch::Tensor> outputs;
  for (int64_t t = 0; t < frames; ++t) {
    auto gates = dense_linear(x, copies[1], copies[2]).narrow(1, 0, h);
    x = dense_addmm(torch::Tensor(), torch::tanh(gates), matrix);
    hidden = gru_cell_from_gates(dense_linear(x, copies[4], copies[6]), hidden, copies[5], copies[7]);
    x = x + hidden;
    outputs.push_back(x);
  }
  FrameLoop result;
  result.outputs = torch::stack(outputs);
  if (scope) result.entries = scope->entries;
  result.gradients = gradients(result.outputs, copies);
  return result;
}
}  // namespace

// Inside a SharedWeightGradients scope the frame loop's weights get the same gradients as without
// it, up to the order of fp32 additions, through one buffer each; every input's gradient is checked.
TEST(DenseKernels, SharedWeightGradientsMatchPerFrameAccumulation) {
  torch::manual_seed(9);
  const auto inputs = frame_loop_inputs(5, 12);
  const auto shared = run_frame_loop(inputs, true), per_frame = run_frame_loop(inputs, false);
  EXPECT_EQ(shared.entries.size(), 4u);  // the Linear's weight, the matrix, w_ih and w_hh
  for (const auto& entry : shared.entries) EXPECT_FALSE(entry.bf16_operand.defined());  // fp32: nothing rounded
  for (size_t i = 0; i < shared.gradients.size(); ++i) {
    const double scale = per_frame.gradients[i].abs().max().item<double>();
    EXPECT_LE((shared.gradients[i] - per_frame.gradients[i]).abs().max().item<double>(), 1e-5 * scale)
        << "input " << i;
  }
  // Without gradients, or with the fused passes off, nothing is shared.
  {
    FusedPassesScope unfused(false);
    EXPECT_EQ(run_frame_loop(inputs, true).entries.size(), 0u);
  }
  torch::NoGradGuard no_grad;
  SharedWeightGradients scope;
  dense_linear(inputs[0], inputs[1], inputs[2]);
  EXPECT_TRUE(scope.entries.empty());
}

// In bf16 the scope rounds each shared weight once and every frame's product takes that copy: the
// outputs are bit for bit those of products that round the weight themselves, the gradients agree
// up to the order of fp32 additions, and each kept copy is its weight's bf16 rounding.
TEST(DenseKernels, SharedScopeRoundsEachWeightToBf16Once) {
  if (const auto why = bf16_unavailable(); !why.empty()) GTEST_SKIP() << why;
  torch::manual_seed(10);
  const auto inputs = frame_loop_inputs(5, 12);
  GemmPrecisionScope bf16(GemmPrecision::bf16);
  const auto shared = run_frame_loop(inputs, true), per_product = run_frame_loop(inputs, false);
  EXPECT_TRUE(torch::equal(shared.outputs, per_product.outputs));
  for (size_t i = 0; i < shared.gradients.size(); ++i) {
    const double scale = per_product.gradients[i].abs().max().item<double>();
    EXPECT_LE((shared.gradients[i] - per_product.gradients[i]).abs().max().item<double>(), 1e-5 * scale)
        << "input " << i;
  }
  ASSERT_EQ(shared.entries.size(), 4u);
  for (const auto& entry : shared.entries) {
    ASSERT_TRUE(entry.bf16_operand.defined());
    EXPECT_TRUE(torch::equal(entry.bf16_operand, entry.weight.detach().to(torch::kBFloat16).contiguous()));
  }
  // The fp32 run of the same loop differs: the products above did run in bf16.
  GemmPrecisionScope fp32(GemmPrecision::fp32);
  EXPECT_FALSE(torch::equal(run_frame_loop(inputs, true).outputs, shared.outputs));
}

// The fused LayerNorm + LeakyReLU (the MS-GCN's) computes libtorch's layer_norm then leaky_relu,
// forward and every gradient, for the GCN's 16 channels and for 20, on enough rows that the
// backward's weight and bias sums run in several chunks.
// The Lie head's two fused tails compute what libtorch's narrow, tanh, mul and cat compute, with
// the same gradients, within float rounding (libmvec's tanh against libtorch's).
TEST(DenseKernels, LieHeadTailsMatchLibtorchOps) {
  torch::manual_seed(14);
  auto ours = leaves({torch::randn({53, 72}) * 2, torch::randn({53, 69}) * 2});
  auto theirs = leaves(ours);
  const auto fused = keep_then_scaled_tanh(ours[0], 3, ours[1] + tanh_columns(ours[0], 3), M_PI);
  const auto expected = torch::cat({theirs[0].narrow(1, 0, 3),
                                    torch::tanh(theirs[1] + torch::tanh(theirs[0].narrow(1, 3, 69))) * M_PI}, 1);
  expect_same_within_rounding(fused, ours, expected, theirs);
  if (fused_gates_available()) EXPECT_FALSE(torch::equal(fused, expected));  // libmvec's tanh ran
  FusedPassesScope unfused(false);
  EXPECT_TRUE(torch::equal(keep_then_scaled_tanh(theirs[0], 3, theirs[1] + tanh_columns(theirs[0], 3), M_PI), expected));
}

TEST(DenseKernels, LayerNormLeakyReLUMatchesLibtorchOps) {
  torch::manual_seed(12);
  for (const int64_t channels : {16, 20}) {
    SCOPED_TRACE(channels);
    // x (N, J, C) with rows of very different scales, weight, bias
    auto ours = leaves({torch::randn({97, 24, channels}) * torch::rand({97, 24, 1}) * 3,
                        torch::randn({channels}), torch::randn({channels}) * 0.5});
    auto theirs = leaves(ours);
    auto out = layer_norm_leaky_relu(ours[0], ours[1], ours[2], 1e-5, 0.2);
    auto expected = torch::leaky_relu(torch::layer_norm(theirs[0], {channels}, theirs[1], theirs[2], 1e-5), 0.2);
    expect_same_within_rounding(out, ours, expected, theirs);
    EXPECT_FALSE(torch::equal(out, expected));  // equal bits would mean libtorch's ops ran
    FusedPassesScope unfused(false);
    EXPECT_TRUE(torch::equal(layer_norm_leaky_relu(theirs[0], theirs[1], theirs[2], 1e-5, 0.2), expected));
  }
}

// A graph through shared weights can be backpropagated only once: a second pass (retain_graph)
// would add the products' gradients into buffers already handed on, so it fails instead.
TEST(DenseKernels, SharedWeightGradientsRefuseASecondBackward) {
  auto x = torch::randn({4, 8}), weight = torch::randn({6, 8}).requires_grad_(true);
  torch::Tensor loss;
  {
    SharedWeightGradients scope;
    loss = (dense_linear(x, weight, torch::Tensor()) + dense_linear(x * 2, weight, torch::Tensor())).sum();
  }
  loss.backward({}, /*retain_graph=*/true);
  const auto expected = x.sum(0).mul(3).expand({6, 8});
  EXPECT_TRUE(torch::allclose(weight.grad(), expected, 1e-5, 1e-5));
  EXPECT_ERROR_CONTAINING(loss.backward(), "backpropagated twice");
}

// bf16_rounded gives the bits libtorch's cast gives, on random bit patterns (every exponent:
// denormals, infinities, ties to even among them), at a length that leaves a tail past the last
// 16 lanes and on a transposed (non-contiguous) view. NaN stays NaN (libtorch's own vectorised and
// scalar casts give different NaN bits).
TEST(DenseKernels, Bf16RoundingIsLibtorchs) {
  torch::manual_seed(13);
  auto bits = torch::randint(std::numeric_limits<int32_t>::min(), std::numeric_limits<int32_t>::max(), {2 * 1037},
                             torch::kInt32);
  bits.narrow(0, 0, 64).bitwise_and_(~0xFFFF).bitwise_or_(0x8000);  // exact ties, odd and even kept bits
  const auto values = bits.view(torch::kFloat32).view({2, 1037});
  for (const auto& tensor : {values, values.t()}) {
    const auto ours = bf16_rounded(tensor), theirs = tensor.to(torch::kBFloat16).contiguous();
    ASSERT_EQ(ours.sizes(), theirs.sizes());
    ASSERT_TRUE(ours.is_contiguous());
    const auto nan = torch::isnan(tensor);
    ASSERT_GT(nan.sum().item<int64_t>(), 0);
    EXPECT_TRUE(torch::equal(torch::isnan(ours), nan));
    EXPECT_TRUE(torch::equal(ours.view(torch::kInt16).masked_fill(nan, 0), theirs.view(torch::kInt16).masked_fill(nan, 0)));
  }
}

// bf16 rounds only the GEMM operands: results stay within bf16's relative precision of fp32's,
// gradients included, and the scope ends where it is closed.
TEST(DenseKernels, Bf16OperandsStayNearFp32) {
  if (const auto why = bf16_unavailable(); !why.empty()) GTEST_SKIP() << why;
  EXPECT_THROW(gemm_precision_from_name("fp16", "--precision"), Error);
  torch::manual_seed(6);
  // x (T, B, 64), a Linear's weight, h0 (B, 64), w_ih, w_hh, b_ih
  auto inputs = leaves({torch::randn({6, 5, 64}), torch::randn({64, 64}) * 0.2, torch::randn({5, 64}),
                        torch::randn({192, 64}) * 0.1, torch::randn({192, 64}) * 0.1, torch::randn({192})});
  const auto run = [&](GemmPrecision precision) {
    GemmPrecisionScope scope(precision);
    auto projected = dense_linear(inputs[0], inputs[1], torch::Tensor());
    auto states = gru_layer_from_gates(dense_linear(projected, inputs[3], inputs[5]), inputs[2], inputs[4],
                                       torch::Tensor());  // (T, B, 64)
    std::vector<torch::Tensor> result{states.detach()};
    for (auto& g : torch::autograd::grad({states.sum()}, inputs)) result.push_back(g);
    return result;
  };
  const auto fp32 = run(GemmPrecision::fp32);
  const auto bf16 = run(GemmPrecision::bf16);
  EXPECT_EQ(gemm_precision(), GemmPrecision::fp32);
  for (size_t i = 0; i < fp32.size(); ++i) {
    const double scale = fp32[i].abs().max().item<double>();
    const double difference = (bf16[i] - fp32[i]).abs().max().item<double>();
    EXPECT_GT(difference, 0.0) << "output " << i << " was not computed in bf16";
    EXPECT_LT(difference, 0.05 * scale) << "output " << i;
  }
}

// A GRU layer (one autograd node over all frames, writing into (T, B, .) buffers) computes bit for
// bit what the same frames give as a loop of GRU cells, the fed-back loop's form: the states, and
// the gradients of the input gates and of h0, in fp32 and bf16, so the two paths cannot drift
// apart (a frame offset, a carry, an operand's rounding). The weights' gradients differ in rounding:
// the layer sums them in one product. H = 20 and B = 9 put every frame's block at an offset that
// is not a multiple of the 16 lanes.
TEST(DenseKernels, GruLayerFramesMatchALoopOfCellsBitForBit) {
  std::vector<GemmPrecision> precisions{GemmPrecision::fp32};
  if (bf16_unavailable().empty()) precisions.push_back(GemmPrecision::bf16);
  torch::manual_seed(12);
  const int64_t frames = 5, batch = 9, h = 20;
  // input gates (T, B, 3H), h0 (B, H), w_hh, b_hh
  const auto inputs = leaves({torch::randn({frames, batch, 3 * h}), torch::randn({batch, h}),
                              torch::randn({3 * h, h}) * 0.4, torch::randn({3 * h})});
  for (const auto precision : precisions) {
    SCOPED_TRACE(precision == GemmPrecision::bf16 ? "bf16" : "fp32");
    GemmPrecisionScope scope(precision);
    auto layer_inputs = leaves(inputs), cell_inputs = leaves(inputs);
    const auto layer = gru_layer_from_gates(layer_inputs[0], layer_inputs[1], layer_inputs[2], layer_inputs[3]);
    std::vector<torch::Tensor> states;
    auto hidden = cell_inputs[1];
    for (int64_t t = 0; t < frames; ++t) {
      hidden = gru_cell_from_gates(cell_inputs[0][t], hidden, cell_inputs[2], cell_inputs[3]);
      states.push_back(hidden);
    }
    const auto cells = torch::stack(states);
    EXPECT_TRUE(torch::equal(layer, cells)) << "max |difference| " << (layer - cells).abs().max().item<double>();
    const auto layer_gradients = gradients(layer, {layer_inputs[0], layer_inputs[1]});
    const auto cell_gradients = gradients(cells, {cell_inputs[0], cell_inputs[1]});
    for (size_t i = 0; i < 2; ++i)
      EXPECT_TRUE(torch::equal(layer_gradients[i], cell_gradients[i]))
          << (i == 0 ? "input gates" : "h0") << ": max |difference| "
          << (layer_gradients[i] - cell_gradients[i]).abs().max().item<double>();
  }
}

TEST(DenseKernels, LinearModuleKeepsTorchNames) {
  // A posegen::Linear is a torch::nn::Linear: same parameter names, so checkpoints load either way.
  Linear layer(48, 40);
  std::vector<std::string> names;
  for (const auto& item : layer->named_parameters()) names.push_back(item.key());
  EXPECT_EQ(names, (std::vector<std::string>{"weight", "bias"}));
}
