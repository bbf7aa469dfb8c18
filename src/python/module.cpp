// The `posegen` Python module: the library's generator, evaluator and kinematics on numpy arrays.
// Like the CLI it is thin: it converts arguments and calls the same library functions, so a Python
// caller gets the CLI's numbers bit for bit. Every posegen::Error becomes posegen.Error (a
// ValueError) carrying the same one-line message; the GIL is released while libtorch computes.
#include <cstring>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <torch/torch.h>

#include "data/bvh_file.h"
#include "data/humanact12.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "evaluation/ablation.h"
#include "evaluation/classifier.h"
#include "evaluation/evaluate.h"
#include "models/sampling.h"
#include "skeleton/axes.h"
#include "skeleton/kinematics.h"
#include "skeleton/skeleton.h"
#include "models/checkpoint.h"
#include "output/bvh.h"
#include "output/render.h"
#include "util/error.h"
#include "util/files.h"
#include "util/threads.h"

namespace py = pybind11;
using posegen::fail;

namespace {

// An array-like (numpy array, list) as a numpy array, or an error naming the argument.
py::array as_array(const py::handle& object, const std::string& name) {
  py::array array = py::array::ensure(object);
  if (!array) fail(name, "expected a numpy array, got " + std::string(py::str(py::type::of(object).attr("__name__"))));
  return array;
}

torch::Tensor tensor_from_array(const py::array& array, torch::ScalarType type) {
  const py::array contiguous = py::array::ensure(array, py::array::c_style);
  const std::vector<int64_t> shape(array.shape(), array.shape() + array.ndim());
  // from_blob borrows numpy's buffer; clone() owns a copy before the GIL is released.
  return torch::from_blob(const_cast<void*>(contiguous.data()), shape, type).clone();
}

// Joints, poses or bone lengths: float32 or float64 only (an integer array is a caller's mistake,
// not something to cast silently), and finite.
torch::Tensor float_tensor(const py::handle& object, const std::string& name) {
  const py::array array = as_array(object, name);
  torch::ScalarType type;
  if (array.dtype().is(py::dtype::of<float>())) {
    type = torch::kFloat32;
  } else if (array.dtype().is(py::dtype::of<double>())) {
    type = torch::kFloat64;
  } else {
    fail(name, "dtype " + std::string(py::str(array.dtype())) + ", expected float32 or float64");
  }
  torch::Tensor tensor = tensor_from_array(array, type);
  if (!torch::isfinite(tensor).all().item<bool>()) fail(name, "contains NaN or Inf");
  return tensor;
}

// Labels: any integer dtype, as int64.
torch::Tensor label_tensor(const py::handle& object, const std::string& name) {
  const py::array array = as_array(object, name);
  const char kind = array.dtype().kind();
  if (kind != 'i' && kind != 'u') fail(name, "dtype " + std::string(py::str(array.dtype())) + ", expected integers");
  return tensor_from_array(py::array::ensure(array.attr("astype")("int64")), torch::kInt64);
}

py::array array_from_tensor(torch::Tensor tensor) {
  tensor = tensor.to(torch::kCPU).contiguous();
  const std::vector<py::ssize_t> shape(tensor.sizes().begin(), tensor.sizes().end());
  auto copy = [&](auto typed) {
    using T = decltype(typed);
    py::array_t<T> out(shape);
    std::memcpy(out.mutable_data(), tensor.data_ptr<T>(), tensor.numel() * sizeof(T));
    return py::array(out);
  };
  switch (tensor.scalar_type()) {
    case torch::kFloat32: return copy(float{});
    case torch::kFloat64: return copy(double{});
    case torch::kInt64: return copy(int64_t{});
    default: fail("posegen", "internal: no numpy conversion for " + std::string(c10::toString(tensor.scalar_type())));
  }
}

py::object dict_from_json(const nlohmann::json& json) {
  return py::module_::import("json").attr("loads")(json.dump());
}

// A coarse HumanAct12 action by name ("run") or class index (4, "4").
std::string action_argument(const py::handle& action) {
  if (py::isinstance<py::str>(action)) return action.cast<std::string>();
  if (py::isinstance<py::int_>(action) && !py::isinstance<py::bool_>(action)) return std::to_string(action.cast<long>());
  fail("action", "expected a name or a class index, got " + std::string(py::str(py::type::of(action).attr("__name__"))));
}

// A sequence of actions: "walk:40,sit:60", as the CLI's --actions, or [("walk", 40), ("sit", 60)].
std::vector<posegen::ActionSegment> segments_argument(const py::handle& actions) {
  if (py::isinstance<py::str>(actions)) return posegen::parse_action_segments(actions.cast<std::string>(), "actions");
  std::vector<posegen::ActionSegment> segments;
  if (!py::isinstance<py::sequence>(actions)) fail("actions", "expected \"ACTION:FRAMES,...\" or a list of (action, frames)");
  for (const auto& item : actions.cast<py::sequence>()) {
    if (!py::isinstance<py::sequence>(item) || py::isinstance<py::str>(item) || py::len(item) != 2 ||
        !py::isinstance<py::int_>(item.cast<py::sequence>()[1]))
      fail("actions", "each segment is a pair (action, frames), got " + std::string(py::str(item)));
    const auto pair = item.cast<py::sequence>();
    const long frames = pair[1].cast<long>();
    if (frames < 1 || frames > posegen::kMaxMotionFrames)
      fail("actions", "segment " + std::string(py::str(item)) + " needs 1 to " +
                          std::to_string(posegen::kMaxMotionFrames) + " frames");
    segments.push_back({action_argument(pair[0]), static_cast<int>(frames)});
  }
  if (segments.empty()) fail("actions", "needs at least one segment");
  return segments;
}

// A trained generator, loaded once and sampled many times.
class Model {
 public:
  Model(const std::optional<std::string>& path, const std::string& device)
      : directory_(path.value_or(posegen::default_model_dir())),
        generator_(posegen::load_generator_or_default(path.value_or(""), posegen::parse_device(device))) {}

  std::vector<std::string> actions() const { return generator_.model_config.action_names(); }
  const std::string& directory() const { return directory_; }
  const posegen::TrainedGenerator& generator() const { return generator_; }

  py::object generate(const py::handle& action, int count, int frames, uint64_t seed,
                      const std::optional<std::string>& bones_from, double temperature,
                      std::optional<double> initial_temperature, const py::handle& actions, const py::handle& start_pose,
                      const py::handle& prefix, std::optional<int> prefix_frames, std::optional<double> guidance,
                      std::optional<int> transition_frames, bool return_labels) {
    posegen::SamplingRequest request;
    if (action.is_none() == actions.is_none()) fail("generate", "give one of action or actions");
    if (!action.is_none()) request.action = action_argument(action);
    if (!actions.is_none()) request.segments = segments_argument(actions);
    if (transition_frames) {
      if (actions.is_none()) fail("transition_frames", "joins the segments of actions; give actions");
      if (*transition_frames < 1) fail("transition_frames", "must be at least 1");
      request.transition_frames = *transition_frames;
    }
    request.count = count;
    request.frames = frames;
    request.seed = seed;
    request.controls = {temperature, initial_temperature, guidance};
    if (bones_from) request.bone_lengths = posegen::bone_lengths_from_clip(*bones_from, generator_.skeleton, 0);
    if (!start_pose.is_none() && !prefix.is_none()) fail("start_pose", "give start_pose or prefix, not both");
    if (prefix_frames && prefix.is_none()) fail("prefix_frames", "needs a prefix");
    if (!start_pose.is_none()) {
      if (py::isinstance<py::str>(start_pose)) {
        const std::string text = start_pose.cast<std::string>();
        request.prefix = posegen::read_start_pose(text, generator_.skeleton, {}, "start_pose");
        request.prefix_source = "start_pose " + text;
      } else {
        const torch::Tensor pose = float_tensor(start_pose, "start_pose");
        const int joints = generator_.skeleton.num_joints();
        if (pose.dim() != 2 || pose.size(0) != joints || pose.size(1) != 3)
          fail("start_pose", "expected one pose (" + std::to_string(joints) + ", 3), got shape " +
                                 posegen::shape_string(pose.sizes()));
        request.prefix = pose.unsqueeze(0);  // (1, J, 3)
        request.prefix_source = "start_pose";
      }
    } else if (!prefix.is_none()) {
      if (py::isinstance<py::str>(prefix)) {
        const std::string path = prefix.cast<std::string>();
        if (!prefix_frames) fail("prefix_frames", "give how many frames of " + path + " the motion starts with");
        request.prefix = posegen::read_clip_frames(path, generator_.skeleton, {}, 0, *prefix_frames,
                                                   "prefix_frames " + std::to_string(*prefix_frames));
        request.prefix_source = "prefix " + path;
      } else {
        torch::Tensor clip = float_tensor(prefix, "prefix");  // (K, J, 3)
        if (prefix_frames) {
          if (*prefix_frames < 1 || clip.dim() < 1 || *prefix_frames > clip.size(0))
            fail("prefix_frames", std::to_string(*prefix_frames) + " is not between 1 and the prefix's " +
                                      (clip.dim() < 1 ? "0" : std::to_string(clip.size(0))) + " frames");
          clip = clip.narrow(0, 0, *prefix_frames);
        }
        request.prefix = clip;
        request.prefix_source = "prefix";
      }
    }
    const posegen::SampledMotions sampled = sample(request);
    py::array joints = array_from_tensor(sampled.joints);
    if (!return_labels) return std::move(joints);
    return py::make_tuple(joints, array_from_tensor(sampled.labels));
  }

  py::array interpolate(const py::handle& action, uint64_t seed_a, uint64_t seed_b, int steps, int frames) {
    posegen::SamplingRequest request;
    request.action = action_argument(action);
    request.frames = frames;
    request.interpolate = {seed_a, seed_b};
    request.steps = steps;
    return array_from_tensor(sample(request).joints);
  }

 private:
  // Joints as float32, as `posegen generate` writes them, so the two agree bit for bit.
  posegen::SampledMotions sample(const posegen::SamplingRequest& request) {
    py::gil_scoped_release release;
    posegen::SampledMotions sampled = posegen::sample_action_motions(generator_, request);
    sampled.joints = sampled.joints.to(torch::kFloat32);  // (N, T, J, 3)
    return sampled;
  }

  std::string directory_;
  posegen::TrainedGenerator generator_;
};

// The standard evaluator: the real data, the Action2Motion classifier and optionally the GCN
// recognizer, with the protocols of `posegen evaluate`.
class Evaluator {
 public:
  Evaluator(const std::string& data, const std::string& classifier, const std::optional<std::string>& recognizer,
            const std::string& device) {
    if (!std::filesystem::is_directory(data)) fail(data, "not a directory (the HumanAct12 folder)");
    posegen::load_action_classifier(classifier);  // a bad classifier fails here, not at the first evaluate
    sources_.data_dir = data;
    sources_.classifier = classifier;
    sources_.recognizer_dir = recognizer.value_or("");
    sources_.device = posegen::parse_device(device);
  }

  py::object evaluate(const py::handle& motions, const py::handle& labels, const std::string& protocol,
                      int replications, int samples, uint64_t seed, bool recenter, const std::string& h0) {
    posegen::EvaluationSources sources = sources_;
    sources.motions = "motions";
    sources.labels = "labels";
    sources.motions_array = float_tensor(motions, "motions");
    sources.labels_array = label_tensor(labels, "labels");
    posegen::EvaluationConfig config = with_protocol(protocol, replications, samples, seed, h0);
    config.recenter_motions = recenter;
    return run(sources, config);
  }

  py::object evaluate_model(const std::optional<std::string>& model, const std::string& protocol, int replications,
                            int samples, uint64_t seed, const std::string& h0, double temperature,
                            std::optional<double> initial_temperature, std::optional<double> guidance) {
    posegen::EvaluationSources sources = sources_;
    sources.model_dir = model.value_or(posegen::default_model_dir());
    posegen::EvaluationConfig config = with_protocol(protocol, replications, samples, seed, h0);
    config.sampling = {temperature, initial_temperature, guidance};
    return run(sources, config);
  }

  py::object evaluate_real(const std::string& protocol, int replications, int samples, uint64_t seed,
                           const std::string& h0) {
    posegen::EvaluationSources sources = sources_;
    sources.real = true;
    return run(sources, with_protocol(protocol, replications, samples, seed, h0));
  }

 private:
  static posegen::EvaluationConfig with_protocol(const std::string& protocol, int replications, int samples,
                                                 uint64_t seed, const std::string& h0) {
    posegen::EvaluationConfig config;
    config.protocol = posegen::parse_protocol(protocol);
    config.replications = replications;
    config.samples = samples;
    config.seed = seed;
    config.initial_hidden = posegen::parse_initial_hidden(h0);
    return config;
  }

  static py::object run(const posegen::EvaluationSources& sources, const posegen::EvaluationConfig& config) {
    nlohmann::json json;
    {
      py::gil_scoped_release release;
      json = posegen::to_json(posegen::evaluate(sources, config));
    }
    return dict_from_json(json);
  }

  posegen::EvaluationSources sources_;
};

// (..., J, 3) with J the skeleton's joint count, or an error naming the argument.
void check_joint_shape(const torch::Tensor& tensor, const posegen::Skeleton& skeleton, const std::string& name) {
  const int joints = skeleton.num_joints();
  if (tensor.dim() < 2 || tensor.size(-2) != joints || tensor.size(-1) != 3)
    fail(name, "expected shape (..., " + std::to_string(joints) + ", 3) for the " + skeleton.name + " skeleton, got " +
                   posegen::shape_string(tensor.sizes()));
}

py::array forward_kinematics(const py::handle& pose_object, const py::handle& lengths_object,
                             const std::string& skeleton_name) {
  const posegen::Skeleton skeleton = posegen::skeleton_by_name(skeleton_name);
  torch::Tensor pose = float_tensor(pose_object, "pose");
  check_joint_shape(pose, skeleton, "pose");
  torch::Tensor lengths = float_tensor(lengths_object, "bone_lengths").to(pose.scalar_type());
  if (lengths.dim() < 1 || lengths.size(-1) != skeleton.num_joints())
    fail("bone_lengths", "expected shape (..., " + std::to_string(skeleton.num_joints()) + "), got " +
                             posegen::shape_string(lengths.sizes()));
  torch::Tensor joints;
  {
    py::gil_scoped_release release;
    torch::NoGradGuard no_grad;
    try {
      joints = posegen::forward_kinematics(skeleton, pose, lengths);
    } catch (const c10::Error&) {
      fail("bone_lengths", "shape " + posegen::shape_string(lengths.sizes()) + " does not broadcast to the pose's " +
                               posegen::shape_string(pose.sizes().slice(0, pose.dim() - 1)));
    }
  }
  return array_from_tensor(joints);
}

py::array inverse_kinematics(const py::handle& joints_object, const std::string& skeleton_name) {
  const posegen::Skeleton skeleton = posegen::skeleton_by_name(skeleton_name);
  torch::Tensor joints = float_tensor(joints_object, "joints");
  check_joint_shape(joints, skeleton, "joints");
  torch::Tensor pose;
  {
    py::gil_scoped_release release;
    torch::NoGradGuard no_grad;
    pose = posegen::inverse_kinematics(skeleton, joints);
  }
  return array_from_tensor(pose);
}

py::array bone_lengths(const py::handle& joints_object, const std::string& skeleton_name) {
  const posegen::Skeleton skeleton = posegen::skeleton_by_name(skeleton_name);
  torch::Tensor joints = float_tensor(joints_object, "joints");
  check_joint_shape(joints, skeleton, "joints");
  return array_from_tensor(posegen::bone_lengths(skeleton, joints));
}

// One sequence (T, J, 3) in metres written by `writer` (output/bvh) as `posegen export` writes it,
// atomically; fps is refused under this function's own argument name, not the CLI's --fps.
using SequenceWriter = std::function<void(const std::string&, const posegen::Skeleton&, const torch::Tensor&, double)>;
void write_sequence(const SequenceWriter& writer, const std::string& path, const py::handle& joints_object, double fps,
                    const std::string& skeleton_name) {
  const posegen::Skeleton skeleton = posegen::skeleton_by_name(skeleton_name);
  torch::Tensor joints = float_tensor(joints_object, "joints");
  check_joint_shape(joints, skeleton, "joints");
  if (joints.dim() != 3)
    fail("joints", "expected one sequence (T, " + std::to_string(skeleton.num_joints()) + ", 3), got " +
                       posegen::shape_string(joints.sizes()) + " (pass motions[i])");
  if (joints.size(0) < 1) fail("joints", "has no frames");
  posegen::check_coordinates_in_range(joints, "joints");
  posegen::require_positive(fps, "fps");
  py::gil_scoped_release release;
  torch::NoGradGuard no_grad;
  writer(path, skeleton, joints, fps);
}

// A BVH file's joints (T, J, 3), by the skeleton's joint names, in metres: what
// `posegen convert FILE.bvh --to joints --unit-scale S` writes, in float64.
py::array read_bvh_array(const std::string& path, const std::string& skeleton_name, double unit_scale,
                          const std::string& up_axis) {
  const posegen::Skeleton skeleton = posegen::skeleton_by_name(skeleton_name);
  posegen::require_positive(unit_scale, "unit_scale");
  posegen::axes_to_humanact12(up_axis, "up_axis");  // refused under Python's name, not the CLI's --bvh-up-axis
  torch::Tensor joints;
  {
    py::gil_scoped_release release;
    joints = posegen::read_bvh_joints(path, skeleton, {up_axis, unit_scale});
  }
  return array_from_tensor(joints);
}

}  // namespace

PYBIND11_MODULE(posegen, m) {
  m.doc() = "posegen: action-conditioned 3D human motion generation and the standard HumanAct12 evaluator";
  py::register_exception<posegen::Error>(m, "Error", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr error) {
    try {
      if (error) std::rethrow_exception(error);
    } catch (const c10::Error& e) {
      PyErr_SetString(PyExc_RuntimeError, e.what_without_backtrace());
    }
  });
  // As the CLI's default --threads 0: all cores (Debian's libtorch starts with one).
  posegen::set_thread_count(0);
  m.def("set_threads", &posegen::set_thread_count, py::arg("threads"),
        "Compute threads for every later call (0 = all cores), as the CLI's --threads.");
  m.def("actions", &posegen::coarse_action_names, "HumanAct12's 12 coarse actions, in class order.");

  py::class_<Model>(m, "Model", "A trained posegen generator (a run or package directory).")
      .def(py::init<const std::optional<std::string>&, const std::string&>(), py::arg("path") = py::none(),
           py::arg("device") = "cpu", "path=None loads the bundled default model (POSEGEN_MODEL, else models/default).")
      .def_property_readonly("actions", &Model::actions, "The action names this model generates, in class order.")
      .def_property_readonly("path", &Model::directory)
      .def_property_readonly("variant", [](const Model& model) { return model.generator().model_config.variant; })
      .def_property_readonly("iterations", [](const Model& model) { return model.generator().iteration; })
      .def_property_readonly("skeleton", [](const Model& model) { return model.generator().skeleton.name; })
      .def_property_readonly("config", [](const Model& model) { return dict_from_json(posegen::to_json(model.generator().model_config)); })
      .def_property_readonly(
          "guidance", [](const Model& model) { return model.generator().sampling.guidance; },
          "The classifier-free guidance scale it samples with unless told otherwise (`posegen package --guidance`; 1: none).")
      .def("generate", &Model::generate, py::arg("action") = py::none(), py::arg("count") = 1, py::arg("frames") = 60,
           py::arg("seed") = 0, py::arg("bones_from") = py::none(), py::arg("temperature") = 1.0,
           py::arg("initial_temperature") = py::none(), py::arg("actions") = py::none(),
           py::arg("start_pose") = py::none(), py::arg("prefix") = py::none(), py::arg("prefix_frames") = py::none(),
           py::arg("guidance") = py::none(), py::arg("transition_frames") = py::none(),
           py::arg("return_labels") = false,
           "Joints (count, frames, J, 3) float32 in metres, frame 0's root at the origin; the same numbers as "
           "`posegen generate` with the same seed. return_labels=True returns (joints, labels): int64 labels "
           "(count,), or with actions each frame's (count, frames), -1 in a transition, as generate writes them. bones_from: a clip (.npy) whose frame 0 gives the bone lengths. "
           "temperature: the noise's scale, as `posegen generate --temperature` (1: as trained); "
           "initial_temperature: z_f's own (None: temperature). guidance: classifier-free guidance's scale, as "
           "--guidance (1: none; None: the model's own, Model.guidance; for a model trained with "
           "training.condition_dropout). actions: instead of action and frames, several "
           "actions in turn, \"walk:40,sit:60\" or [(\"walk\", 40), (\"sit\", 60)], as --actions (with "
           "transition_frames between two segments, 15 unless given: 40 + 15 + 60). start_pose: "
           "joints (J, 3) in metres or \"FILE[:FRAME]\", the motion's frame 0, as --start-pose. prefix: joints "
           "(K, J, 3) or a clip file, the motion's first frames (prefix_frames of them), as --prefix. With a start "
           "pose or prefix the motion keeps its position and bone lengths.")
      .def("interpolate", &Model::interpolate, py::arg("action"), py::arg("seed_a"), py::arg("seed_b"),
           py::arg("steps") = 8, py::arg("frames") = 60,
           "Joints (steps, frames, J, 3): z_f moved linearly from seed_a's to seed_b's (models with an initial-frame VAE: init, proposed, proposed-plus).");

  py::class_<Evaluator>(m, "Evaluator", "The standard HumanAct12 evaluator of `posegen evaluate`.")
      .def(py::init<const std::string&, const std::string&, const std::optional<std::string>&, const std::string&>(),
           py::arg("data"), py::arg("classifier"), py::arg("recognizer") = py::none(), py::arg("device") = "cpu",
           "data: the HumanAct12 folder; classifier: Action2Motion's action_recognition_model_humanact12.tar; "
           "recognizer: a GCN recognizer directory, adding fid_gcn.")
      .def("evaluate", &Evaluator::evaluate, py::arg("motions"), py::arg("labels"), py::arg("protocol") = "matched",
           py::arg("replications") = 20, py::arg("samples") = 3000, py::arg("seed") = 0, py::arg("recenter") = false,
           py::arg("h0") = "randn",
           "Scores joints (N, T, J, 3) or (N, T, 3J) in metres with labels (N,): the dict `posegen evaluate "
           "--motions --json` writes. Motions are scored as given unless recenter=True.")
      .def("evaluate_model", &Evaluator::evaluate_model, py::arg("model") = py::none(), py::arg("protocol") = "matched",
           py::arg("replications") = 20, py::arg("samples") = 3000, py::arg("seed") = 0, py::arg("h0") = "randn",
           py::arg("temperature") = 1.0, py::arg("initial_temperature") = py::none(), py::arg("guidance") = py::none(),
           "Scores a trained model (None: the bundled default) as `posegen evaluate --model [--temperature] "
           "[--initial-temperature] [--guidance]`.")
      .def("evaluate_real", &Evaluator::evaluate_real, py::arg("protocol") = "matched", py::arg("replications") = 20,
           py::arg("samples") = 3000, py::arg("seed") = 0, py::arg("h0") = "randn",
           "Real motions against real motions, as `posegen evaluate --real`.");

  m.def(
      "ablation",
      [](const std::string& evaluations, bool partial) {
        return dict_from_json(posegen::ablation_json(posegen::load_ablation(evaluations, partial)));
      },
      py::arg("evaluations"), py::arg("partial") = false,
      "The dict `posegen ablation --json` writes for a folder of evaluation files (real, a2m, init, gcn, "
      "proposed, optional proposed-plus; more seeds as VARIANT-seedN): rows, claim verdicts, the extension criteria.");
  m.def(
      "write_bvh",
      [](const std::string& path, const py::handle& joints, double fps, const std::string& skeleton,
         const std::string& up_axis) {
        posegen::axes_to_humanact12(up_axis, "up_axis");  // refused before any work
        const auto writer = [&](const std::string& file, const posegen::Skeleton& skeleton_, const torch::Tensor& joints_,
                                double fps_) { posegen::write_bvh(file, skeleton_, joints_, fps_, up_axis); };
        write_sequence(writer, path, joints, fps, skeleton);
      },
      py::arg("path"), py::arg("joints"), py::arg("fps") = 20.0, py::arg("skeleton") = "humanact12",
      py::arg("up_axis") = "y",
      "Writes one sequence of joints (T, J, 3) in metres as BVH (Blender, MotionBuilder, three.js), the "
      "file `posegen export --bvh [--bvh-up-axis]` writes for it; up_axis: the file's (y: BVH's convention).");
  m.def(
      "write_joints_json",
      [](const std::string& path, const py::handle& joints, double fps, const std::string& skeleton) {
        write_sequence(&posegen::write_joints_json, path, joints, fps, skeleton);
      },
      py::arg("path"), py::arg("joints"), py::arg("fps") = 20.0, py::arg("skeleton") = "humanact12",
      "Writes one sequence of joints (T, J, 3) as per-frame JSON for web viewers, as `posegen export --json`.");
  m.def(
      "render",
      [](const std::string& path, const py::handle& joints, double fps, const std::string& skeleton,
         const std::optional<std::string>& caption, int every, const std::optional<std::string>& up) {
        posegen::RenderOptions options;
        if (every < 1) fail("every", "must be at least 1");
        options.every = every;
        if (caption) options.captions = {*caption};
        if (up) options.up = posegen::parse_up_axis(*up, "up");
        const auto writer = [&](const std::string& file, const posegen::Skeleton& skeleton_, const torch::Tensor& joints_,
                                double fps_) { posegen::render_file(file, skeleton_, joints_.unsqueeze(0), 0, fps_, options); };
        write_sequence(writer, path, joints, fps, skeleton);
      },
      py::arg("path"), py::arg("joints"), py::arg("fps") = 20.0, py::arg("skeleton") = "humanact12",
      py::arg("caption") = py::none(), py::arg("every") = 4, py::arg("up") = py::none(),
      "Draws one sequence of joints (T, J, 3) in metres in the format the path's extension names: a looping "
      ".gif or an .mp4 (needs ffmpeg) at fps, or a grid of every `every`-th frame as .png, .svg or .pdf; the "
      "file `posegen render --gif/--mp4/--out` writes for it. caption: text before each panel's frame number "
      "(the CLI's --labels); up: x, y, z, -x, -y or -z (None: from the skeleton's spine).");
  m.def("read_bvh", &read_bvh_array, py::arg("path"), py::arg("skeleton") = "humanact12", py::arg("unit_scale") = 1.0,
        py::arg("up_axis") = "y",
        "A BVH file's joints (T, J, 3) float64 in posegen's axes, each skeleton joint found by its name among the "
        "file's; unit_scale: metres per file unit (0.01 for centimetres); up_axis: the file's (BVH's convention: y).");
  m.def(
      "bvh_frame_rate", [](const std::string& path) { return 1.0 / posegen::read_bvh(path).frame_time; },
      py::arg("path"),
      "A BVH file's frames per second (1 / its Frame Time): the fps to write it back at, as `posegen export` does.");
  m.def(
      "skeleton_from_bvh", [](const std::string& path) { return dict_from_json(posegen::bvh_skeleton_json(path)); },
      py::arg("path"),
      "The skeleton of a BVH file's hierarchy as a dict, the JSON `posegen convert FILE.bvh --to skeleton` writes "
      "(joints at their parent's place left out, listed under left_out); saved with json.dump, its path is a "
      "skeleton= for read_bvh, write_bvh, fk and ik.");
  m.def("fk", &forward_kinematics, py::arg("pose"), py::arg("bone_lengths"), py::arg("skeleton") = "humanact12",
        "Pose (..., J, 3) (root position, then one axis-angle per joint) and bone lengths (..., J) -> joints (..., J, 3).");
  m.def("ik", &inverse_kinematics, py::arg("joints"), py::arg("skeleton") = "humanact12",
        "Joints (..., J, 3) -> pose (..., J, 3) by Action2Motion's swing rotations.");
  m.def("bone_lengths", &bone_lengths, py::arg("joints"), py::arg("skeleton") = "humanact12",
        "Joints (..., J, 3) -> bone lengths (..., J); entry 0 (the root) is 0.");
}
