// Owns drawing motions with Cairo: the paper's grid of frames (PNG, SVG, PDF),
// the one-row-per-sample overview, and animated GIFs (giflib). One camera and
// scale for every panel of a figure; the up axis comes from the skeleton's
// spine as it lies in the data.
#pragma once
#include <array>
#include <optional>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "skeleton/axes.h"
#include "skeleton/skeleton.h"

namespace posegen {

// A perspective camera looking at a set of points from the front, slightly
// above and to the side, that fits them all in a square panel.
struct Camera {
  std::array<double, 3> position, right, up, forward;
  double focal = 1;  // pixels per unit of x/z, for a panel of `panel_size`
  double panel_size = 240;
  // (J, 3) -> (J, 2) pixel coordinates in a panel, y down.
  std::vector<std::array<double, 2>> project(const torch::Tensor& joints) const;
};
Camera fit_camera(const torch::Tensor& points, const std::array<double, 3>& up, double panel_size);

struct RenderOptions {
  int every = 4;          // frame step between panels
  int columns = 8;        // panels per row in the grid
  double panel_size = 240;
  std::optional<std::array<double, 3>> up;  // default: inferred
  std::vector<std::string> captions;        // per sample (action name); empty -> none
};

struct PanelBox {
  double x, y, size;
  int sample, frame;
};
// Panel rectangles of the grid for T frames: frame 0 top left, every k-th frame after it.
std::vector<PanelBox> grid_layout(int frames, const RenderOptions& options);

// motions (N, T, J, 3). The grid shows sample `index`; the overview one row per sample.
// The format follows the extension: .png, .svg or .pdf.
void render_grid(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions, int index,
                 const RenderOptions& options);
void render_overview(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions,
                     const RenderOptions& options);
// Sample `index`, looping, at `fps`: every frame, or every gif_timing(fps).frame_step-th above 50 fps.
void write_gif(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions, int index, double fps,
               const RenderOptions& options);
// A GIF's delays are whole centiseconds, and browsers play a delay under 2 cs as 10 cs, so a 120 fps
// capture written frame by frame would play at a twelfth of its speed. Up to 50 fps every frame is
// kept; above, every frame_step-th, the step from the smallest that allows 2 cs to twice it whose
// rounded delay is nearest the motion's own speed (the smallest step on a tie).
struct GifTiming {
  int frame_step = 1;
  int delay_centiseconds = 5;
};
GifTiming gif_timing(double fps);

// One frame per motion frame, as an MP4 through ffmpeg (H.264 by default), when ffmpeg is installed.
void write_mp4(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions, int index, double fps,
               const RenderOptions& options);
bool ffmpeg_available();

// The colours bones are drawn in, by chain side (for tests and legends).
std::array<double, 3> side_colour(const std::string& side);

}  // namespace posegen
