#include <gtest/gtest.h>

#include <cairo.h>

#include <cmath>
#include <fstream>
#include <numeric>
#include <sstream>

#include "data/bvh_file.h"
#include "data/humanact12.h"
#include "data/npy.h"
#include "output/bvh.h"
#include "cli/plot_logs.h"
#include "util/chart.h"
#include "output/render.h"
#include "skeleton/kinematics.h"
#include "test_helpers.h"
#include "util/error.h"

using namespace posegen;

namespace {

const std::string kWalkClip = "/data/HumanAct12/P01G01R02F0927T1025A0201.npy";

struct Image {
  int width = 0, height = 0;
  std::vector<uint32_t> pixels;
  std::array<int, 3> rgb(int x, int y) const {
    const uint32_t p = pixels[y * width + x];
    return {int((p >> 16) & 0xff), int((p >> 8) & 0xff), int(p & 0xff)};
  }
};

Image load_png(const std::string& path) {
  cairo_surface_t* surface = cairo_image_surface_create_from_png(path.c_str());
  EXPECT_EQ(cairo_surface_status(surface), CAIRO_STATUS_SUCCESS) << path;
  Image image;
  image.width = cairo_image_surface_get_width(surface);
  image.height = cairo_image_surface_get_height(surface);
  const int stride = cairo_image_surface_get_stride(surface);
  const unsigned char* data = cairo_image_surface_get_data(surface);
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) image.pixels.push_back(reinterpret_cast<const uint32_t*>(data + y * stride)[x]);
  cairo_surface_destroy(surface);
  return image;
}

// Which chain side's colour a pixel is close to ("" for none).
std::string bone_side(const std::array<int, 3>& rgb) {
  for (const std::string side : {"left", "right", "centre"}) {
    const auto c = side_colour(side);
    int distance = 0;
    for (int k = 0; k < 3; ++k) distance += std::abs(rgb[k] - int(c[k] * 255));
    if (distance < 40) return side;
  }
  return "";
}

std::string humanact12_clip(const std::string& shared) { return shared + kWalkClip; }

torch::Tensor rotation_about(char axis, double degrees) {
  const double a = degrees * M_PI / 180, c = std::cos(a), s = std::sin(a);
  if (axis == 'X') return torch::tensor({1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c}, torch::kFloat64).view({3, 3});
  if (axis == 'Y') return torch::tensor({c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c}, torch::kFloat64).view({3, 3});
  return torch::tensor({c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0}, torch::kFloat64).view({3, 3});
}

// The writer's BVH read back by data/bvh_file (whose own known-answer tests are in
// test_bvh_file.cpp): the largest distance of any joint from where it was.
double bvh_round_trip_error(const Skeleton& skeleton, const torch::Tensor& joints) {
  const BvhMotion motion = parse_bvh(bvh_text(skeleton, joints, 20), "round trip");
  return (bvh_joints_for_skeleton(motion, skeleton, "y", "round trip") - joints.to(torch::kFloat64)).abs().max().item<double>();
}

}  // namespace

TEST(Render, GridHasTheExpectedPanelsAndBonesInsideThem) {
  POSEGEN_REQUIRE_SHARED(shared);
  auto clip = read_npy(humanact12_clip(shared)).narrow(0, 0, 60).unsqueeze(0);  // (1, 60, 24, 3)
  RenderOptions options;
  options.every = 4;
  options.captions = {"walk"};
  const std::string path = test::temp_path("grid.png");
  render_grid(path, humanact12_skeleton(), clip, 0, options);
  const Image image = load_png(path);
  const auto boxes = grid_layout(60, options);
  ASSERT_EQ(boxes.size(), 15u);  // frames 1, 5, ..., 57
  EXPECT_EQ(image.width, 8 * 240);
  EXPECT_EQ(image.height, 2 * 240);
  int64_t background = 0;
  for (uint32_t p : image.pixels) background += (p & 0xffffff) == 0xffffff;
  EXPECT_LT(background, static_cast<int64_t>(image.pixels.size()) * 98 / 100);  // not all background
  EXPECT_GT(background, static_cast<int64_t>(image.pixels.size()) / 2);
  for (const auto& box : boxes) {
    std::map<std::string, int> counts;
    int near_edge = 0;
    for (int y = static_cast<int>(box.y); y < box.y + box.size; ++y)
      for (int x = static_cast<int>(box.x); x < box.x + box.size; ++x) {
        const std::string side = bone_side(image.rgb(x, y));
        if (side.empty()) continue;
        ++counts[side];
        if (x < box.x + 2 || x >= box.x + box.size - 2 || y >= box.y + box.size - 2) ++near_edge;
      }
    EXPECT_GT(counts["left"], 20) << "panel at frame " << box.frame;
    EXPECT_GT(counts["right"], 20) << "panel at frame " << box.frame;
    EXPECT_GT(counts["centre"], 20) << "panel at frame " << box.frame;
    EXPECT_EQ(near_edge, 0) << "bones touch the edge of the panel at frame " << box.frame;
  }
  // The unused panel slot in the last row stays blank.
  int drawn = 0;
  for (int y = 250; y < 470; ++y)
    for (int x = 7 * 240 + 5; x < 8 * 240 - 5; ++x) drawn += !bone_side(image.rgb(x, y)).empty();
  EXPECT_EQ(drawn, 0);
}

TEST(Render, PanelCaptionsNumberSequencesOnlyWhenThereAreSeveral) {
  RenderOptions options;
  options.captions = {"walk", "drink"};
  EXPECT_EQ(panel_caption(options, 0, 1, 0), "walk  frame 1");
  EXPECT_EQ(panel_caption(options, 1, 2, 9), "drink  #1  frame 10");
  EXPECT_EQ(panel_caption(RenderOptions{}, 0, 1, 4), "frame 5");
  EXPECT_EQ(panel_caption(RenderOptions{}, 2, 3, 4), "#2  frame 5");
}

TEST(Render, PerFrameLabelsCaptionEachPanelWithItsFramesAction) {
  // Labels (N, T), as `generate --actions` writes them: the caption follows the frame.
  const auto labels = torch::tensor({1, 1, 1, 6, 6, 6, 4, 4, 4, 4, 6, 6}, torch::kLong).view({2, 6});
  const ActionLabels named = action_labels(labels, 2, 6, coarse_action_names(), "labels.npy");
  EXPECT_EQ(named.captions, (std::vector<std::string>{"walk > sit", "drink > sit"}));
  ASSERT_EQ(named.per_frame.size(), 2u);
  RenderOptions options;
  options.captions = named.captions;
  options.frame_captions = named.per_frame;
  EXPECT_EQ(panel_caption(options, 0, 2, 2), "walk  #0  frame 3");
  EXPECT_EQ(panel_caption(options, 0, 2, 3), "sit  #0  frame 4");
  EXPECT_EQ(panel_caption(options, 1, 2, 5), "sit  #1  frame 6");
  // One label per motion names the motion, and no frame list.
  const ActionLabels per_motion = action_labels(torch::tensor({10, 11}, torch::kLong), 2, 6, coarse_action_names(), "l.npy");
  EXPECT_EQ(per_motion.captions, (std::vector<std::string>{"boxing", "throw"}));
  EXPECT_TRUE(per_motion.per_frame.empty());
  EXPECT_ERROR_CONTAINING(action_labels(labels, 2, 7, coarse_action_names(), "labels.npy"),
                          "labels.npy: labels of shape (2, 6) for 2 motions of 7 frames (expected (2,) or (2, 7))");
  EXPECT_ERROR_CONTAINING(action_labels(labels, 3, 6, coarse_action_names(), "labels.npy"), "labels.npy: labels of shape");
  EXPECT_ERROR_CONTAINING(action_labels(torch::tensor({1, 2, 3}), 2, 6, coarse_action_names(), "l.npy"),
                          "l.npy: 3 labels for 2 motions");
  EXPECT_ERROR_CONTAINING(action_labels(labels + 10, 2, 6, coarse_action_names(), "l.npy"), "l.npy: label 16 is not an action");
  // Transition frames (-1) between two actions are named after both; only per-frame labels have them.
  const auto with_transitions = torch::tensor({1, -1, -1, 6, 6, -1, -1, -1, 4, 4, -1, 4}, torch::kLong).view({2, 6});
  const ActionLabels between = action_labels(with_transitions, 2, 6, coarse_action_names(), "labels.npy");
  EXPECT_EQ(between.captions, (std::vector<std::string>{"walk > sit", "drink > drink"}));
  EXPECT_EQ(between.per_frame[0], (std::vector<std::string>{"walk", "walk to sit", "walk to sit", "sit", "sit", "sit to end"}));
  EXPECT_EQ(between.per_frame[1][0], "start to drink");
  EXPECT_EQ(between.per_frame[1][4], "drink to drink");
  EXPECT_ERROR_CONTAINING(action_labels(torch::tensor({1, -1}, torch::kLong), 2, 6, coarse_action_names(), "l.npy"),
                          "l.npy: label -1 is not an action (0-11)");
  EXPECT_ERROR_CONTAINING(action_labels(with_transitions - 1, 2, 6, coarse_action_names(), "l.npy"),
                          "l.npy: label -2 is not an action (0-11, or -1 between two)");
}

TEST(Render, StandingPersonIsRightWayUp) {
  POSEGEN_REQUIRE_SHARED(shared);
  auto clip = read_npy(humanact12_clip(shared)).narrow(0, 0, 1).unsqueeze(0);  // one standing frame
  const auto up = infer_up_axis(humanact12_skeleton(), clip);
  EXPECT_EQ(up, (std::array<double, 3>{0, -1, 0}));  // HumanAct12 is y-down
  const std::string path = test::temp_path("standing.png");
  render_grid(path, humanact12_skeleton(), clip, 0, RenderOptions{});
  const Image image = load_png(path);
  int top = -1, bottom = -1;
  std::string top_side, bottom_side;
  for (int y = 20; y < image.height; ++y)  // below the caption
    for (int x = 0; x < image.width; ++x) {
      const std::string side = bone_side(image.rgb(x, y));
      if (side.empty()) continue;
      if (top < 0) top = y, top_side = side;
      bottom = y, bottom_side = side;
    }
  ASSERT_GE(top, 0);
  EXPECT_EQ(top_side, "centre");  // the head
  EXPECT_NE(bottom_side, "centre");  // a foot
  // The figure fills its panel (the camera fits the projection, at 85% of the panel's larger
  // span), rather than a corner of it.
  EXPECT_GT(bottom - top, 0.7 * 240) << "from row " << top << " to " << bottom;
  // The camera agrees: the head projects above the feet.
  const Camera camera = fit_camera(clip[0][0], up, 240);
  const auto points = camera.project(clip[0][0]);
  EXPECT_LT(points[15][1], points[10][1]);
  EXPECT_LT(points[15][1], points[11][1]);
  // Forcing the wrong up axis turns the figure upside down.
  RenderOptions flipped;
  flipped.up = parse_up_axis("y");
  render_grid(path, humanact12_skeleton(), clip, 0, flipped);
  const Image upside_down = load_png(path);
  for (int y = 20; y < upside_down.height && top_side != "x"; ++y)
    for (int x = 0; x < upside_down.width; ++x)
      if (!bone_side(upside_down.rgb(x, y)).empty()) {
        EXPECT_NE(bone_side(upside_down.rgb(x, y)), "centre");
        top_side = "x";
        break;
      }
}

TEST(Render, VectorFormatsAndGifFrameCount) {
  POSEGEN_REQUIRE_SHARED(shared);
  auto clip = read_npy(humanact12_clip(shared)).narrow(0, 0, 60).unsqueeze(0);
  RenderOptions options;
  options.every = 20;
  render_grid(test::temp_path("grid.svg"), humanact12_skeleton(), clip, 0, options);
  render_grid(test::temp_path("grid.pdf"), humanact12_skeleton(), clip, 0, options);
  EXPECT_NE(read_file(test::temp_path("grid.svg")).find("<svg"), std::string::npos);
  EXPECT_EQ(read_file(test::temp_path("grid.pdf")).substr(0, 5), "%PDF-");
  const std::string gif_path = test::temp_path("clip.gif");
  write_gif(gif_path, humanact12_skeleton(), clip, 0, 20, RenderOptions{});
  EXPECT_EQ(test::read_gif_delays(gif_path), std::vector<int>(60, 5));  // 20 fps
  // 30 fps has no whole-centisecond delay: 3 and 4 alternate so that the loop lasts 2 s, not 1.8.
  write_gif(gif_path, humanact12_skeleton(), clip, 0, 30, RenderOptions{});
  const auto delays = test::read_gif_delays(gif_path);
  ASSERT_EQ(delays.size(), 60u);
  EXPECT_EQ(std::accumulate(delays.begin(), delays.end(), 0), 200);
  EXPECT_EQ(std::vector<int>(delays.begin(), delays.begin() + 6), (std::vector<int>{3, 4, 3, 3, 4, 3}));
}

// Browsers play a GIF delay under 2 cs as 10 cs, so a fast capture keeps every k-th frame, the
// fewest it must leave out; and delays are whole centiseconds, so they alternate between the true
// delay rounded down and up, the running total never more than half a centisecond off.
TEST(Render, GifTimingPlaysEveryRateAtItsOwnSpeed) {
  EXPECT_EQ(gif_timing(20).frame_step, 1);
  EXPECT_EQ(gif_timing(50).frame_step, 1);
  EXPECT_EQ(gif_timing(60).frame_step, 2);
  EXPECT_EQ(gif_timing(100).frame_step, 2);
  EXPECT_EQ(gif_timing(120).frame_step, 3);
  EXPECT_EQ(gif_timing(20).delay_centiseconds(7), 5);
  EXPECT_EQ(gif_timing(100).delay_centiseconds(7), 2);
  for (double fps : {0.5, 5.0, 23.976, 24.0, 25.0, 29.97, 30.0, 50.0, 51.0, 59.94, 60.0, 72.0, 90.0, 119.88, 120.0,
                     144.0, 240.0, 480.0, 1000.0}) {
    const GifTiming timing = gif_timing(fps);
    const double frame_centiseconds = 100.0 / fps;
    EXPECT_GE(timing.frame_step * frame_centiseconds, 2 - 1e-9) << fps;
    EXPECT_LT((timing.frame_step - 1) * frame_centiseconds, 2) << fps;  // no smaller step would do
    const double wanted = timing.frame_step * frame_centiseconds;      // what one kept frame stands for
    int64_t total = 0;
    for (int64_t k = 0; k < 5000; ++k) {
      const int delay = timing.delay_centiseconds(k);
      ASSERT_GE(delay, 2) << fps << " frame " << k;
      ASSERT_LT(std::abs(delay - wanted), 1) << fps << " frame " << k;
      total += delay;
      ASSERT_LE(std::abs(total - (k + 1) * wanted), 0.5 + 1e-6) << fps << " frame " << k;
    }
  }
  EXPECT_ERROR_CONTAINING(gif_timing(0), "--fps: must be a positive number");
  EXPECT_ERROR_CONTAINING(gif_timing(1e6), "--fps: a GIF cannot play");
  EXPECT_ERROR_CONTAINING(gif_timing(1e-3), "--fps: a GIF cannot hold a frame for 1000");
}

TEST(Render, Mp4WhenFfmpegIsInstalled) {
  POSEGEN_REQUIRE_SHARED(shared);
  if (!ffmpeg_available()) GTEST_SKIP() << "ffmpeg not installed: MP4 output not tested";
  auto clip = read_npy(humanact12_clip(shared)).narrow(0, 0, 30).unsqueeze(0);
  const std::string path = test::temp_path("clip.mp4");
  write_mp4(path, humanact12_skeleton(), clip, 0, 20, RenderOptions{});
  const std::string bytes = read_file(path);
  ASSERT_GT(bytes.size(), 1000u);
  EXPECT_EQ(bytes.substr(4, 4), "ftyp");
  // ffprobe counts the frames back.
  const std::string count_file = test::temp_path("mp4_frames.txt");
  const std::string command = "ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames "
                              "-of csv=p=0 " + path + " > " + count_file;
  ASSERT_EQ(std::system(command.c_str()), 0);
  EXPECT_EQ(std::stoi(read_file(count_file)), 30);
}

TEST(Bvh, EulerRoundTrip) {
  torch::manual_seed(2);
  for (int i = 0; i < 200; ++i) {
    auto r = exp_map(torch::randn({3}, torch::kFloat64) * 1.5);
    const auto e = euler_zxy(r);
    auto back = torch::matmul(torch::matmul(rotation_about('Z', e[0] * 180 / M_PI), rotation_about('X', e[1] * 180 / M_PI)),
                              rotation_about('Y', e[2] * 180 / M_PI));
    ASSERT_LT((back - r).abs().max().item<double>(), 1e-9);
  }
  auto lock = torch::matmul(rotation_about('Z', 30), rotation_about('X', 90));
  const auto e = euler_zxy(lock);
  auto back = torch::matmul(torch::matmul(rotation_about('Z', e[0] * 180 / M_PI), rotation_about('X', e[1] * 180 / M_PI)),
                            rotation_about('Y', e[2] * 180 / M_PI));
  EXPECT_LT((back - lock).abs().max().item<double>(), 1e-9);
}

TEST(Bvh, RoundTripsRealClipsAndGeneratedMotion) {
  POSEGEN_REQUIRE_SHARED(shared);
  const Skeleton& skeleton = humanact12_skeleton();
  const MotionDataset dataset = load_humanact12(test::humanact12_dir());
  double worst = 0;
  for (size_t i = 0; i < dataset.clips.size(); i += 97) worst = std::max(worst, bvh_round_trip_error(skeleton, dataset.clips[i].joints));
  EXPECT_LT(worst, 1e-4);
  // Fixed bone lengths (as generated motions have): rotation channels only.
  torch::manual_seed(3);
  auto generated = forward_kinematics(skeleton, torch::randn({40, 24, 3}, torch::kFloat64), dataset.mean_bone_lengths());
  const std::string text = bvh_text(skeleton, generated, 20);
  EXPECT_EQ(text.find("CHANNELS 6", text.find("JOINT")), std::string::npos);
  EXPECT_LT(bvh_round_trip_error(skeleton, generated), 1e-4);
  // Action2Motion's generated samples.
  auto samples = read_npy(shared + "/data/action2motion-samples/joints_motion_joints500000.npy").view({20, 60, 24, 3});
  EXPECT_LT(bvh_round_trip_error(skeleton, samples[3]), 1e-4);
  std::cout << "BVH round trip max error over " << (dataset.clips.size() + 96) / 97 << " real clips: " << worst << " m\n";
}

TEST(CommandLine, RenderAndExportRejectBadInputs) {
  POSEGEN_REQUIRE_SHARED(shared);
  const std::string clip = humanact12_clip(shared);
  const std::string wrong = test::temp_path("wrong_shape_motion.npy");
  write_npy(wrong, torch::zeros({4, 5, 6}));
  // A finite value near double's range used to come out of IK and the BVH writer as inf and NaN.
  const std::string huge = test::temp_path("huge_coordinate_motion.npy");
  auto huge_values = torch::zeros({2, 4, 72}, torch::kFloat64);
  huge_values.index_put_({1, 2, 5 * 3 + 1}, 1e200);
  write_npy(huge, huge_values);
  const std::string huge_message = "huge_coordinate_motion.npy: sequence 1, frame 2, joint 5: value 1e+200 is beyond 1e+06";
  struct Case {
    std::string arguments, expected;
  };
  const std::vector<Case> cases = {
      {"render " + wrong + " --out " + test::temp_path("x.png"), "expected shape"},
      {"render " + clip + " --index 3 --out " + test::temp_path("x.png"), "out of range"},
      {"render " + clip + " --out /nonexistent-dir/x.png", "/nonexistent-dir/x.png"},
      {"render " + clip + " --out " + test::temp_path("x.bmp"), "unknown figure format"},
      {"export " + clip + " --bvh /nonexistent-dir/x.bvh", "/nonexistent-dir/x.bvh"},
      {"export " + clip + " --index 1 --bvh " + test::temp_path("x.bvh"), "out of range"},
      {"export " + huge + " --index 1 --bvh " + test::temp_path("x.bvh"), huge_message},
      {"render " + huge + " --out " + test::temp_path("x.png"), huge_message},
      {"convert " + huge + " --to lie --out " + test::temp_path("x.npy"), huge_message},
      {"render " + clip + " --up w --out " + test::temp_path("x.png"), "unknown axis"},
      {"render " + clip + " --every 0 --out " + test::temp_path("x.png"), "--every 0: must be at least 1"},
      // A frame rate of NaN used to pass the `fps <= 0` test and reach the BVH's Frame Time.
      {"export " + clip + " --fps nan --bvh " + test::temp_path("x.bvh"), "--fps: must be a positive number"},
      {"export " + clip + " --fps 0 --json " + test::temp_path("x.json"), "--fps: must be a positive number"},
      {"render " + clip + " --fps -2 --gif " + test::temp_path("x.gif"), "--fps: must be a positive number"},
      {"report --motions " + clip + " --fps 0 --out " + test::temp_path("x.html"), "--fps: must be a positive number"},
      // Argument errors too are one line with status 1 (CLI11 printed two, with its own codes).
      {"render " + clip + " --no-such-option", "posegen: error: "},
      {"evaluate --real", "--data is required"},
  };
  for (const auto& c : cases) {
    auto result = test::run_posegen(c.arguments);
    EXPECT_EQ(result.exit_code, 1) << c.arguments;
    EXPECT_NE(result.output.find(c.expected), std::string::npos) << c.arguments << "\n" << result.output;
    EXPECT_EQ(std::count(result.output.begin(), result.output.end(), '\n'), 1) << result.output;
  }
  auto ok = test::run_posegen("export " + clip + " --bvh " + test::temp_path("ok.bvh") + " --json " +
                              test::temp_path("ok.json") + " --npy " + test::temp_path("ok.npy"));
  ASSERT_EQ(ok.exit_code, 0) << ok.output;
  auto json = nlohmann::json::parse(read_file(test::temp_path("ok.json")));
  EXPECT_EQ(json["frames"].size(), 99u);
  EXPECT_EQ(json["frames"][0].size(), 24u);
  EXPECT_EQ(read_npy(test::temp_path("ok.npy")).sizes(), (std::vector<int64_t>{99, 24, 3}));
}

// plot-logs overlays the loss columns of several logs and refuses what is not a training log.
TEST(PlotLogs, OverlaysRunsAndRefusesBadLogs) {
  const std::string first = test::temp_path("plot_a.csv"), second = test::temp_path("plot_b.csv");
  write_text_atomically(first, "iteration,total,recon,iterations_per_second\n1,3,2,5\n2,2,1.5,5\n3,1,1,5\n");
  write_text_atomically(second, "iteration,total,recon,iterations_per_second\n1,3.1,2.1,4\n2,2.2,1.4,4\n3,1.2,0.9,4\n");
  const std::string png = test::temp_path("plot.png");
  std::filesystem::remove(png);
  EXPECT_EQ(cli::plot_training_logs({first, second}, {"fp32", "bf16"}, png), "wrote " + png + " (2 panels, 2 runs)");
  EXPECT_EQ(read_file(png).substr(1, 3), "PNG");
  auto result = test::run_posegen("plot-logs " + first + " " + second + " --labels one --out " + png);
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_NE(result.output.find("--labels: 1 labels for 2 logs"), std::string::npos) << result.output;
  const std::string ragged = test::temp_path("plot_ragged.csv");
  write_text_atomically(ragged, "iteration,total,recon,iterations_per_second\n1,3,2\n");
  result = test::run_posegen("plot-logs " + ragged + " --out " + png);
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_NE(result.output.find(ragged + ": row 2 has 3 of 4 columns"), std::string::npos) << result.output;
  const std::string missing = test::temp_path("plot_missing.csv");
  write_text_atomically(missing, "iteration,total,iterations_per_second\n1,3,2\n");
  EXPECT_THROW(cli::plot_training_logs({first, missing}, {}, png), Error);
}
