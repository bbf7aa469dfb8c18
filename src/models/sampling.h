// Owns sampling motions from a trained generator: noise from a seed, FK with
// chosen bone lengths, interpolation of the initial-frame latent.
#pragma once
#include <optional>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "models/checkpoint.h"
#include "models/generator.h"

namespace posegen {

// How sampling draws from a trained generator; the defaults sample it as trained (and guided as
// its package says: SamplingConfig).
struct SamplingControls {
  // How far each standard-normal draw goes from the mean: z = mu + temperature * sigma * eps.
  // Below 1 trades variety for more typical motions; 0 gives each label's one most likely
  // motion, whatever the seed.
  double temperature = 1.0;                   // the per-frame prior's noise
  std::optional<double> initial_temperature;  // z_f's (models with the initial-frame VAE); unset: `temperature`
  // Classifier-free guidance's scale (MotionGenerator::sample): above 1 pushes each frame further
  // from the model's motion without an action, towards what tells this action apart; 1 is none.
  // Only for a model trained with training.condition_dropout > 0. Unset: the model's own default
  // (TrainedGenerator::sampling, 1 unless its package set one).
  std::optional<double> guidance;
  double initial() const { return initial_temperature.value_or(temperature); }
  double guidance_for(const TrainedGenerator& generator) const { return guidance.value_or(generator.sampling.guidance); }
  // Whether these controls sample any model as it would sample by default.
  bool change_nothing() const { return temperature == 1.0 && initial() == 1.0 && guidance.value_or(1.0) == 1.0; }
};
// Fails, naming the option, unless each temperature and the guidance is a number in [0, 10], and
// unless `generator` (where given) learned the condition without an action that guidance needs.
void check_sampling_controls(const SamplingControls& controls, const TrainedGenerator* generator = nullptr);

// Samples joints (N, T, J, 3) in metres for `labels` (N,), frame 0's root at the
// origin. `bone_lengths` (J,) defaults to the training set's mean.
torch::Tensor sample_joints(TrainedGenerator& generator, const torch::Tensor& labels, int frames, uint64_t seed,
                            const torch::Tensor& bone_lengths = torch::Tensor(),
                            const SamplingControls& controls = {});
// The same from explicit noise (for interpolation), and optionally from given first poses
// `prefix` (N | 1, K, J, 3) in the model's representation (MotionGenerator::sample). Sampling holds
// every frame's input projections, about 4 KB a sequence and frame, so a large request runs in
// slices of at most `max_batch` sequences and kSamplingMaxSequenceFrames sequence-frames (a long
// motion runs in smaller slices, a guided one in half as many); each sequence's draws are its own,
// whatever the slicing.
constexpr int64_t kSamplingMaxBatch = 4096;
constexpr int64_t kSamplingMaxSequenceFrames = kSamplingMaxBatch * 60;
torch::Tensor sample_joints_with_noise(TrainedGenerator& generator, const torch::Tensor& labels,
                                       const SampleNoise& noise, const torch::Tensor& bone_lengths,
                                       int64_t max_batch = kSamplingMaxBatch, const torch::Tensor& prefix = {},
                                       PrefixReading reading = PrefixReading::own_poses, int time_frames = 0,
                                       double guidance = 1.0);

// K sequences whose z_f moves linearly from seed A's to seed B's, with seed A's
// per-frame noise held fixed. Needs the initial-frame VAE (init, proposed).
torch::Tensor interpolate_initial_latent(TrainedGenerator& generator, int label, int frames, uint64_t seed_a,
                                         uint64_t seed_b, int steps, const torch::Tensor& bone_lengths = torch::Tensor(),
                                         const SamplingControls& controls = {});

// A motion from given first frames (a start pose, a prefix) is the model's continuation of them
// read as its own poses (PrefixReading::own_poses), fading in over kPrefixFadeFrames frames after
// them from the continuation of them read as ground truth: read as its own, the model keeps to the
// action, but its first step leaves the given pose faster than real motion does. That fades in in
// turn from the given frames carried on (carry_on): a prefix's last step run on and slowing, a
// start pose held.
//
// A sequence of actions is sampled segment by segment, each the model's own motion of its action
// from its own start (fresh GRU states, its own time counter from 0 to 1), so every segment is what
// `generate --action` gives for that action. Between segments s - 1 and s come kTransitionFrames
// frames of their own, labelled kTransitionLabel (data/humanact12.h): segment s - 1's own continuation past its end,
// blended (smoothstep weights, each bone turning along its shorter arc: blend_joints) into
// the lead-in to segment s's first pose (lead_in); segment s is placed where that continuation ends
// (place_after).
// So a switch carries no jump in speed, and neither segment's frames are mixed with the other
// action's. Started from segment s - 1's last pose instead, switched mid-sequence in one pass, or
// with the blend inside either segment, a segment is far less often named as its action by the
// Action2Motion classifier (docs/model.md).
constexpr int kPrefixFadeFrames = 10;
// The default transition, 15 frames: over 10, a switch between unlike poses (standing to seated,
// arms across) exceeded the real data's p99 speed twice as often as the model's own motion over as
// many frames. SamplingRequest::transition_frames chooses another.
constexpr int kTransitionFrames = 15;
// The most frames a sequence of actions may add up to (a frame count must fit an int).
constexpr int64_t kMaxMotionFrames = 1000000;
// Moves `motion` (N, T, J, 3), in place and rigidly, to carry on where `before` (N, T', J, 3) ends:
// frame 0's root onto the last root of `before` across the ground, and its floor (the lowest point it
// reaches, the largest y in posegen's y-down axes) onto the floor of `before`, so a standing segment
// after a sitting one neither floats nor sinks. It keeps the model's own heading for the action.
void place_after(torch::Tensor motion, const torch::Tensor& before);
// The `frames` frames (N, F, J, 3) that lead into `motion` (N, T, J, 3), which a transition blends
// into: its first step run backwards, each frame's step kLeadInDecay times the next one's (bone by
// bone, as blend_joints turns them), so the transition reaches the segment at the segment's own
// speed. Into the segment's first pose held, it came to a standstill and then set off at once: the
// largest acceleration at the seam. A one-frame `motion` is held.
torch::Tensor lead_in(const Skeleton& skeleton, const torch::Tensor& motion, int64_t frames,
                      const torch::Tensor& lengths);
// The `frames` frames (N, F, J, 3) that carry `clip` (N, K, J, 3) on past its end: its last step run
// on, slowing as a lead-in does (lead_in of the clip reversed in time), which a continued clip
// fades in from. Without them, the model's first steps after a given clip were about twice as
// fast as the clip's last one, and its first step from a start pose over the real data's p99
// speed four times as often as real frames. A one-frame clip (a start pose) is held.
torch::Tensor carry_on(const Skeleton& skeleton, const torch::Tensor& clip, int64_t frames,
                       const torch::Tensor& lengths);
// 0.5: a lead-in one first step long in all. With 0.3 to 0.6, the seams above the real data's p99
// acceleration fell alike (from 7 to 2 in 1320 two-action sequences, one draw for every value); from
// 0.7 on, the lead-in's own swing raised the transitions' largest acceleration.
constexpr double kLeadInDecay = 0.5;
// One action of a sequence of actions, held for `frames` frames.
struct ActionSegment {
  std::string action;  // name or index
  int frames = 0;
};
// "walk:40,sit:60" -> {{walk, 40}, {sit, 60}}; fails naming `option` on a malformed list or a
// segment of fewer than one frame.
std::vector<ActionSegment> parse_action_segments(const std::string& text, const std::string& option = "--actions");

// What to sample from a generator: one of its actions, how many sequences, how long, from which seed.
struct SamplingRequest {
  std::string action;  // name or index
  int count = 1;
  int frames = 60;     // may exceed the training crop
  // Several actions in turn (kTransitionFrames says how they join); when set, `action` and
  // `frames` are unused and the motion is the segments' total length and a transition's between each two.
  std::vector<ActionSegment> segments;
  int transition_frames = kTransitionFrames;  // between two segments, at least 1
  // (K, J, 3) joints in metres on the model's skeleton: the motion's first K frames, exactly, which
  // the model reads before it samples the rest (K = 1: a start pose). The motion keeps the prefix's
  // position (frame 0's root is the prefix's, not the origin) and its bone lengths.
  torch::Tensor prefix;
  std::string prefix_source = "prefix";  // names the prefix in errors: its file
  uint64_t seed = 0;
  torch::Tensor bone_lengths;         // (J,); undefined: the training set's mean
  std::vector<uint64_t> interpolate;  // empty, or {SEED_A, SEED_B}: z_f moves between two seeds
  int steps = 8;                      // sequences along the interpolation
  SamplingControls controls;
};

struct SampledMotions {
  Skeleton skeleton;
  torch::Tensor joints;  // (N, T, J, 3) metres, frame 0's root at the origin (or the prefix's)
  torch::Tensor labels;  // (N,) int64; (N, T), each frame's action, for several segments
  std::string action;    // the action's name; for several segments their names joined by " > "
  std::vector<ActionSegment> segments;  // the actions by name, with their frames (one for one action)
  std::vector<std::string> class_names;  // the model's actions, in label order
};
// Samples `request` from `generator`: what `posegen generate` writes, `render --action` draws
// and the Python module returns.
SampledMotions sample_action_motions(TrainedGenerator& generator, const SamplingRequest& request);

}  // namespace posegen
