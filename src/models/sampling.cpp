#include "models/sampling.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "data/dataset.h"
#include "data/humanact12.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "skeleton/kinematics.h"
#include "util/error.h"
#include "util/files.h"
#include "util/threads.h"

namespace posegen {

namespace {
torch::Device model_device(TrainedGenerator& generator) {
  auto parameters = generator.model->parameters();
  return parameters.empty() ? torch::Device(torch::kCPU) : parameters.front().device();
}
}  // namespace

torch::Tensor sample_joints_with_noise(TrainedGenerator& generator, const torch::Tensor& labels,
                                       const SampleNoise& noise, const torch::Tensor& bone_lengths, int64_t max_batch,
                                       const torch::Tensor& prefix, PrefixReading reading, int time_frames,
                                       double guidance) {
  const int64_t count = labels.size(0), frames = noise.frames.size(1);
  if (max_batch < 1) fail("sampling", "max_batch must be at least 1");
  const bool prefix_per_row = prefix.defined() && prefix.size(0) > 1;
  // Guided, each sequence runs as two rows (with and without its action): half as many a slice.
  const int64_t branches = guidance != 1.0 ? 2 : 1;
  const int64_t slice_rows =
      std::max<int64_t>(1, std::min(max_batch, std::max<int64_t>(1, kSamplingMaxSequenceFrames / frames)) / branches);
  if (count > slice_rows) {
    torch::Tensor joints;  // (N, T, J, 3), filled slice by slice so that no second copy is made
    for (int64_t start = 0; start < count; start += slice_rows) {
      const int64_t rows = std::min(slice_rows, count - start);
      auto slice = sample_joints_with_noise(generator, labels.narrow(0, start, rows), noise.rows(start, rows),
                                            bone_lengths, slice_rows * branches,
                                            prefix_per_row ? prefix.narrow(0, start, rows) : prefix, reading,
                                            time_frames, guidance);
      if (!joints.defined()) {
        std::vector<int64_t> shape = slice.sizes().vec();
        shape[0] = count;
        joints = torch::empty(shape, slice.options());
      }
      joints.narrow(0, start, rows).copy_(slice);
    }
    return joints;
  }
  torch::NoGradGuard no_grad;
  auto poses = generator.model->sample(labels.to(model_device(generator)), noise, prefix, reading, time_frames,
                                       guidance);  // (N, T, J, 3)
  auto lengths = (bone_lengths.defined() ? bone_lengths : generator.mean_bone_lengths).to(poses.options());
  auto joints = forward_kinematics(generator.skeleton, poses, lengths);
  joints = joints - joints.select(1, 0).select(1, 0).unsqueeze(1).unsqueeze(1);  // frame 0's root at the origin
  return joints.to(torch::kCPU);
}

void check_sampling_controls(const SamplingControls& controls, const TrainedGenerator* generator) {
  for (const auto& [value, option] : {std::pair{controls.temperature, "--temperature"},
                                      std::pair{controls.initial(), "--initial-temperature"},
                                      std::pair{controls.guidance.value_or(1.0), "--guidance"}})
    if (!std::isfinite(value) || value < 0 || value > 10) {
      std::ostringstream given;
      given << value;
      fail(option, std::string("must be a number in [0, 10] (1: as trained), got ") + given.str());
    }
  if (generator && controls.guidance) check_guidance(*controls.guidance, *generator, "--guidance");
}

namespace {
// The noise is drawn at unit scale and then scaled, so that one seed's motions at two
// temperatures share their draws (and temperature 1 is bit-identical to no scaling).
SampleNoise scaled(SampleNoise noise, const SamplingControls& controls) {
  if (controls.initial() != 1.0) noise.initial = noise.initial * controls.initial();
  if (controls.temperature != 1.0) noise.frames = noise.frames * controls.temperature;
  return noise;
}
}  // namespace

torch::Tensor sample_joints(TrainedGenerator& generator, const torch::Tensor& labels, int frames, uint64_t seed,
                            const torch::Tensor& bone_lengths, const SamplingControls& controls) {
  check_sampling_controls(controls, &generator);
  auto rng = at::detail::createCPUGenerator(seed);
  SampleNoise noise = draw_sample_noise(labels.size(0), frames, generator.model_config.latent_size, rng,
                                        generator.model_config.initial_prior_components);
  return sample_joints_with_noise(generator, labels, scaled(std::move(noise), controls), bone_lengths, kSamplingMaxBatch,
                                  {}, PrefixReading::own_poses, 0, controls.guidance_for(generator));
}

torch::Tensor interpolate_initial_latent(TrainedGenerator& generator, int label, int frames, uint64_t seed_a,
                                         uint64_t seed_b, int steps, const torch::Tensor& bone_lengths,
                                         const SamplingControls& controls) {
  check_sampling_controls(controls, &generator);
  if (!generator.model_config.initial_frame_vae)
    fail("--interpolate", "the '" + generator.model_config.variant +
                              "' model has no initial-frame latent z_f (use init, proposed or proposed-plus, "
                              "e.g. --model models/proposed)");
  if (steps < 2) fail("--steps", "must be at least 2");
  const int latent = generator.model_config.latent_size, components = generator.model_config.initial_prior_components;
  auto rng_a = at::detail::createCPUGenerator(seed_a), rng_b = at::detail::createCPUGenerator(seed_b);
  SampleNoise a = scaled(draw_sample_noise(1, frames, latent, rng_a, components), controls);
  SampleNoise b = scaled(draw_sample_noise(1, frames, latent, rng_b, components), controls);
  // z_f itself moves along the line, so the two ends are the two seeds' samples even where they
  // come from different components of a mixture prior.
  torch::NoGradGuard no_grad;
  auto one_label = torch::full({1}, label, torch::TensorOptions().dtype(torch::kLong).device(model_device(generator)));
  auto z_a = generator.model->initial_latent(one_label, a).cpu(), z_b = generator.model->initial_latent(one_label, b).cpu();
  auto weights = torch::linspace(0, 1, steps).unsqueeze(1);  // (K, 1)
  SampleNoise noise;
  noise.initial_latent = (1 - weights) * z_a + weights * z_b;  // (K, Z)
  noise.frames = a.frames.expand({steps, frames, latent}).contiguous();
  auto labels = torch::full({steps}, label, torch::kLong);
  return sample_joints_with_noise(generator, labels, noise, bone_lengths, kSamplingMaxBatch, {}, PrefixReading::own_poses,
                                  0, controls.guidance_for(generator));
}

namespace {
// The motions are held whole, to be written or drawn, and may be copied once on the way to a
// file: a request past half the machine's memory is refused up front, not ended by the kernel's
// out-of-memory kill halfway through.
void check_fits_in_memory(int64_t sequences, int frames, int joints, const std::string& request) {
  const double bytes = static_cast<double>(sequences) * frames * joints * 3 * sizeof(float);
  const double memory = static_cast<double>(sysconf(_SC_PHYS_PAGES)) * static_cast<double>(sysconf(_SC_PAGE_SIZE));
  if (memory <= 0 || 2 * bytes <= memory) return;
  std::ostringstream message;
  message << std::fixed;
  message.precision(1);
  message << "the motions would take " << bytes / 1e9 << " GB, more than half of the machine's " << memory / 1e9
          << " GB of memory (ask for fewer sequences or frames, in several runs with different --seed values)";
  fail(request, message.str());
}
}  // namespace

std::vector<ActionSegment> parse_action_segments(const std::string& text, const std::string& option) {
  std::vector<ActionSegment> segments;
  std::stringstream list(text);
  std::string item;
  while (std::getline(list, item, ',')) {
    const auto colon = item.rfind(':');
    const std::string frames = colon == std::string::npos ? "" : item.substr(colon + 1);
    if (colon == 0 || frames.empty() || frames.size() > 6 || !std::all_of(frames.begin(), frames.end(), ::isdigit))
      fail(option + " " + text, "expected ACTION:FRAMES[,ACTION:FRAMES...], e.g. walk:40,sit:60; got '" + item + "'");
    segments.push_back({item.substr(0, colon), std::stoi(frames)});
    if (segments.back().frames < 1) fail(option + " " + text, "segment '" + item + "' has no frames");
  }
  if (segments.empty() || text.back() == ',') fail(option + " " + text, "expected ACTION:FRAMES[,ACTION:FRAMES...]");
  return segments;
}

void place_after(torch::Tensor motion, const torch::Tensor& before) {
  constexpr int64_t down = 1;
  auto shift = before.select(1, before.size(1) - 1).select(1, 0) - motion.select(1, 0).select(1, 0);  // (N, 3)
  const auto floor = [](const torch::Tensor& joints) { return std::get<0>(joints.select(3, down).flatten(1).max(1)); };
  shift.select(1, down).copy_(floor(before) - floor(motion));
  motion.add_(shift.view({-1, 1, 1, 3}));
}

torch::Tensor lead_in(const Skeleton& skeleton, const torch::Tensor& motion, int64_t frames,
                      const torch::Tensor& lengths) {
  const std::vector<int64_t> shape = {motion.size(0), frames, motion.size(2), motion.size(3)};
  const auto first = motion.narrow(1, 0, 1).expand(shape);
  const auto second = motion.narrow(1, std::min<int64_t>(1, motion.size(1) - 1), 1).expand(shape);
  std::vector<double> steps_back(frames);  // how many first steps frame i lies before the segment
  double reach = 0, speed = 1;
  for (int64_t before = 1; before <= frames; ++before) {
    speed *= kLeadInDecay;
    reach += speed;
    steps_back[frames - before] = reach;
  }
  const auto weights = -torch::tensor(steps_back, motion.options().dtype(torch::kFloat64)).view({frames, 1, 1});
  return blend_joints(skeleton, first, second, weights, lengths);  // (N, F, J, 3)
}

torch::Tensor carry_on(const Skeleton& skeleton, const torch::Tensor& clip, int64_t frames,
                       const torch::Tensor& lengths) {
  return lead_in(skeleton, clip.flip(1), frames, lengths).flip(1);  // (N, F, J, 3)
}

namespace {
void check_prefix(const Skeleton& skeleton, const torch::Tensor& prefix, const std::string& source, int frames) {
  const int64_t joints = skeleton.num_joints();
  if (prefix.dim() != 3 || prefix.size(1) != joints || prefix.size(2) != 3)
    fail(source, "shape " + shape_string(prefix.sizes()) + ", expected (K, " + std::to_string(joints) +
                     ", 3) joints on the model's skeleton");
  if (prefix.size(0) < 1) fail(source, "has no frames");
  if (prefix.size(0) >= frames)
    fail(source, "its " + std::to_string(prefix.size(0)) + " frames leave none of the " + std::to_string(frames) +
                     " to sample (ask for more frames)");
  if (!torch::isfinite(prefix).all().item<bool>()) fail(source, "contains NaN or Inf");
}

// `to` (N, F, J, 3) faded in from `from` over its F frames, in place, by smoothstep weights rising
// from above 0 to below 1, bone by bone (blend_joints: every bone keeps its length `lengths` (J,)).
void fade_in(const Skeleton& skeleton, torch::Tensor to, const torch::Tensor& from, const torch::Tensor& lengths) {
  const int64_t frames = to.size(1);
  const auto x = (torch::arange(1, frames + 1, to.options()) / (frames + 1)).view({frames, 1, 1});
  const auto weights = x * x * (3 - 2 * x);  // (F, 1, 1)
  to.copy_(blend_joints(skeleton, from, to, weights, lengths));
}

// `frames` frames of action `label` for `count` sequences with draws from `rng`. Given `prefix`
// joints (N | 1, K, J, 3) in metres, the motion starts with them, exactly and at their place: the
// model reads them by IK with frame 0's root moved to the origin, as training crops are, and
// carries on as kPrefixFadeFrames says. The time counter runs from 0 to 1 over `time_frames`
// (a segment's own length, when it is sampled with the transition's frames more).
torch::Tensor sample_stretch(TrainedGenerator& generator, int64_t count, int label, int frames, at::Generator& rng,
                             const torch::Tensor& lengths, const SamplingControls& controls,
                             const torch::Tensor& prefix, int time_frames) {
  const auto labels = torch::full({count}, label, torch::kLong);
  SampleNoise noise = scaled(draw_sample_noise(count, frames, generator.model_config.latent_size, rng,
                                               generator.model_config.initial_prior_components),
                             controls);
  if (!prefix.defined())
    return sample_joints_with_noise(generator, labels, noise, lengths, kSamplingMaxBatch, {}, PrefixReading::own_poses,
                                    time_frames, controls.guidance_for(generator));
  const auto given = prefix.to(torch::kFloat64);
  const auto root = given.select(1, 0).narrow(1, 0, 1).unsqueeze(1);  // (N | 1, 1, 1, 3)
  const auto poses = inverse_kinematics(generator.skeleton, given - root).to(torch::kFloat32);
  auto joints = sample_joints_with_noise(generator, labels, noise, lengths, kSamplingMaxBatch, poses,
                                         PrefixReading::own_poses, time_frames, controls.guidance_for(generator));
  const int64_t given_frames = prefix.size(1);
  const int64_t fade = std::min<int64_t>(kPrefixFadeFrames, frames - given_frames);
  const auto as_ground_truth = sample_joints_with_noise(generator, labels, noise, lengths, kSamplingMaxBatch, poses,
                                                        PrefixReading::ground_truth, time_frames, controls.guidance_for(generator));
  fade_in(generator.skeleton, joints.narrow(1, given_frames, fade), as_ground_truth.narrow(1, given_frames, fade),
          lengths);
  const auto relative = (given - root).to(joints.dtype()).expand({count, -1, -1, -1});  // (N, K, J, 3)
  fade_in(generator.skeleton, joints.narrow(1, given_frames, fade), carry_on(generator.skeleton, relative, fade, lengths),
          lengths);
  joints = joints + root.to(joints.dtype());
  joints.narrow(1, 0, given_frames).copy_(prefix.to(joints.dtype()).expand({count, -1, -1, -1}));
  return joints;  // (N, T, J, 3)
}

}  // namespace

SampledMotions sample_action_motions(TrainedGenerator& generator, const SamplingRequest& request) {
  if (request.count < 1) fail("--count", "must be at least 1");
  check_sampling_controls(request.controls, &generator);
  const bool interpolating = !request.interpolate.empty(), segmented = !request.segments.empty();
  int frames = request.frames;
  if (segmented) {
    if (request.transition_frames < 1) fail("--transition-frames", "must be at least 1");
    int64_t total = request.transition_frames * static_cast<int64_t>(request.segments.size() - 1);
    for (const auto& segment : request.segments) {
      if (segment.frames < 1) fail("--actions", "segment '" + segment.action + "' has no frames");
      total += segment.frames;
    }
    if (total > kMaxMotionFrames)
      fail("--actions", "the segments and transitions add up to " + std::to_string(total) + " frames, more than " +
                            std::to_string(kMaxMotionFrames));
    frames = static_cast<int>(total);
  }
  if (frames < 2)
    fail(segmented ? "--actions" : "--frames", segmented ? "the segments add up to fewer than 2 frames" : "must be at least 2");
  if (interpolating && (segmented || request.prefix.defined()))
    fail("--interpolate", "moves z_f between two seeds' samples of one action; it takes no --actions, --start-pose or --prefix");
  check_fits_in_memory(interpolating ? request.steps : request.count, frames, generator.skeleton.num_joints(),
                       (interpolating ? "--steps " + std::to_string(request.steps)
                                      : "--count " + std::to_string(request.count)) +
                           (segmented ? " x " + std::to_string(frames) + " frames (--actions)"
                                      : " x --frames " + std::to_string(frames)));
  const std::vector<std::string> actions = generator.model_config.action_names();
  const auto label_of = [&](const std::string& action, const std::string& option) {
    const int label = class_index(action, actions, option);
    if (label >= generator.model_config.num_classes)
      fail(option + " " + action, "model has only " + std::to_string(generator.model_config.num_classes) + " classes");
    return label;
  };
  SampledMotions sampled;
  std::vector<int> labels;  // one per segment
  for (const auto& segment : segmented ? request.segments : std::vector<ActionSegment>{{request.action, frames}}) {
    labels.push_back(label_of(segment.action, segmented ? "--actions" : "--action"));
    sampled.segments.push_back({actions[labels.back()], segment.frames});
  }
  torch::Tensor lengths = request.bone_lengths;
  if (lengths.defined() && (lengths.dim() != 1 || lengths.size(0) != generator.skeleton.num_joints()))
    fail("bone lengths", "shape " + shape_string(lengths.sizes()) + ", expected (" +
                             std::to_string(generator.skeleton.num_joints()) + ",) for the model's skeleton");
  torch::Tensor prefix;  // (1, K, J, 3)
  if (request.prefix.defined()) {
    if (lengths.defined()) fail(request.prefix_source, "gives the bone lengths itself; drop --bones-from");
    check_prefix(generator.skeleton, request.prefix, request.prefix_source, sampled.segments[0].frames);
    prefix = request.prefix.to(torch::kFloat64).unsqueeze(0);
    lengths = bone_lengths(generator.skeleton, prefix[0][0]).to(torch::kFloat32);
  }
  if (interpolating) {
    if (request.interpolate.size() != 2) fail("--interpolate", "needs two seeds: SEED_A SEED_B");
    sampled.joints = interpolate_initial_latent(generator, labels[0], frames, request.interpolate[0],
                                                request.interpolate[1], request.steps, lengths, request.controls);
  } else {
    if (!lengths.defined()) lengths = generator.mean_bone_lengths;
    // Segment by segment (kTransitionFrames): each but the last is sampled with the transition's
    // frames more, its own continuation that the transition blends from, its time counter reaching
    // 1 at its own last frame.
    auto rng = at::detail::createCPUGenerator(request.seed);
    const int64_t count = request.count;
    std::vector<torch::Tensor> pieces;  // (N, L, J, 3): segment, transition, segment, ...
    torch::Tensor continuation;         // (N, transition frames, J, 3): the last segment's, past its end
    for (size_t s = 0; s < sampled.segments.size(); ++s) {
      const int length = sampled.segments[s].frames;
      const int more = s + 1 < sampled.segments.size() ? request.transition_frames : 0;
      torch::Tensor stretch = sample_stretch(generator, count, labels[s], length + more, rng, lengths, request.controls,
                                             s == 0 ? prefix : torch::Tensor(), length);
      if (s > 0) {
        place_after(stretch, torch::cat({pieces.back(), continuation}, 1));
        torch::Tensor transition = lead_in(generator.skeleton, stretch, continuation.size(1), lengths);
        fade_in(generator.skeleton, transition, continuation, lengths);
        pieces.push_back(transition);
      }
      pieces.push_back(stretch.narrow(1, 0, length));
      if (more > 0) continuation = stretch.narrow(1, length, more);
    }
    sampled.joints = pieces.size() == 1 ? pieces[0].contiguous() : torch::cat(pieces, 1);
  }
  sampled.skeleton = generator.skeleton;
  sampled.class_names = actions;
  const int64_t count = sampled.joints.size(0);
  if (sampled.segments.size() == 1) {
    sampled.labels = torch::full({count}, labels[0], torch::kLong);
    sampled.action = sampled.segments[0].action;
  } else {
    std::vector<torch::Tensor> per_frame;
    for (size_t s = 0; s < labels.size(); ++s) {
      if (s > 0) per_frame.push_back(torch::full({request.transition_frames}, kTransitionLabel, torch::kLong));
      per_frame.push_back(torch::full({sampled.segments[s].frames}, labels[s], torch::kLong));
      sampled.action += (s ? " > " : "") + sampled.segments[s].action;
    }
    sampled.labels = torch::cat(per_frame).unsqueeze(0).expand({count, frames}).contiguous();  // (N, T)
  }
  return sampled;
}

}  // namespace posegen
