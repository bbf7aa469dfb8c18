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
// above and to the side, that fits them all in a square panel: their projection is centred and
// fills 85% of the panel's width or height, whichever it reaches first.
struct Camera {
  std::array<double, 3> position, right, up, forward;
  double focal = 1;  // pixels per unit of x/z, for a panel of `panel_size`
  double panel_size = 240;
  // The projected centre of the fitted points (in units of x/z), drawn at the panel's centre.
  double centre_x = 0, centre_y = 0;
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
  // Per sample and frame, where a motion holds several actions in turn (`generate --actions`):
  // a panel's caption then names its own frame's action.
  std::vector<std::vector<std::string>> frame_captions;
};

struct PanelBox {
  double x, y, size;
  int sample, frame;
};
// A panel's caption: the sample's caption (its action, or its frame's), its number in the file only when the file
// holds several sequences (a lone sequence would read "#0"), and the frame, counted from 1.
std::string panel_caption(const RenderOptions& options, int sample, int sequences, int frame);
// Panel rectangles of the grid for T frames: frame 0 top left, every k-th frame after it.
std::vector<PanelBox> grid_layout(int frames, const RenderOptions& options);

// motions (N, T, J, 3). The grid shows sample `index`; the overview one row per sample.
// The format follows the extension: .png, .svg or .pdf.
void render_grid(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions, int index,
                 const RenderOptions& options);
void render_overview(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions,
                     const RenderOptions& options);
// Sample `index`, looping, at `fps`: every gif_timing(fps).frame_step-th frame, at its delays.
void write_gif(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions, int index, double fps,
               const RenderOptions& options);
// A GIF's delays are whole centiseconds, and browsers play a delay under 2 cs as 10 cs, so a 120 fps
// capture written frame by frame would play at a twelfth of its speed, and one fixed rounded delay
// plays a 30 fps motion 11% fast. So the GIF keeps every frame_step-th frame, the smallest step
// whose frames stand for at least 2 cs, and the k-th kept frame's delay brings the running total to
// the whole centisecond nearest k + 1 kept frames' true time: each delay is the true one rounded
// down or up, and any stretch of the loop lasts its true length to within a centisecond (30 fps:
// every frame at 3, 4, 3, 3, 4, 3 ...; 120 fps: every 3rd frame at 2, 3, 2, 3 ...).
struct GifTiming {
  int frame_step = 1;
  double kept_frame_centiseconds = 5;  // the true time one kept frame stands for
  int delay_centiseconds(int64_t kept_frame) const;
};
GifTiming gif_timing(double fps);

// One frame per motion frame, as an MP4 through ffmpeg (H.264 by default), when ffmpeg is installed.
void write_mp4(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions, int index, double fps,
               const RenderOptions& options);
bool ffmpeg_available();
// Sample `index` in the format the path's extension names: .gif (write_gif), .mp4 (write_mp4), or
// a grid figure (render_grid: .png, .svg, .pdf). What Python's posegen.render writes.
void render_file(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions, int index, double fps,
                 const RenderOptions& options);

// The colours bones are drawn in, by chain side (for tests and legends).
std::array<double, 3> side_colour(const std::string& side);

}  // namespace posegen
