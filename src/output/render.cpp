#include "output/render.h"

#include <cairo-pdf.h>
#include <cairo-svg.h>
#include <cairo.h>
#include <gif_lib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <cstdlib>
#include <functional>
#include <limits>
#include <sstream>
#include <unistd.h>

#include "util/chart.h"
#include "util/error.h"
#include "util/files.h"

namespace posegen {
namespace {

using Vec = std::array<double, 3>;
double dot(const Vec& a, const Vec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec cross(const Vec& a, const Vec& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec scale(const Vec& a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
Vec add(const Vec& a, const Vec& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
Vec sub(const Vec& a, const Vec& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec normalise(const Vec& a) { return scale(a, 1.0 / std::sqrt(std::max(dot(a, a), 1e-30))); }

constexpr double kCaptionHeight = 18;

std::string extension_of(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext;
}

// A Cairo surface of the format the file name asks for, written atomically on finish().
class Canvas {
 public:
  Canvas(const std::string& path, double width, double height) : path_(path), ext_(extension_of(path)) {
    if (ext_ == ".png") {
      surface_ = cairo_image_surface_create(CAIRO_FORMAT_RGB24, static_cast<int>(width), static_cast<int>(height));
    } else if (ext_ == ".svg") {
      surface_ = cairo_svg_surface_create_for_stream(&Canvas::append, &vector_bytes_, width, height);
    } else if (ext_ == ".pdf") {
      surface_ = cairo_pdf_surface_create_for_stream(&Canvas::append, &vector_bytes_, width, height);
    } else {
      fail(path, "unknown figure format (use .png, .svg or .pdf)");
    }
    cr_ = cairo_create(surface_);
    cairo_set_source_rgb(cr_, 1, 1, 1);
    cairo_paint(cr_);
  }
  ~Canvas() {
    if (cr_) cairo_destroy(cr_);
    if (surface_) cairo_surface_destroy(surface_);
  }
  cairo_t* cr() { return cr_; }
  void finish() {
    cairo_destroy(cr_);
    cr_ = nullptr;
    if (ext_ == ".png") {
      cairo_surface_flush(surface_);
      write_png_atomically(path_, surface_);
    } else {
      cairo_surface_finish(surface_);
      write_text_atomically(path_, vector_bytes_);
    }
  }

 private:
  static cairo_status_t append(void* closure, const unsigned char* data, unsigned int length) {
    static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
    return CAIRO_STATUS_SUCCESS;
  }
  std::string path_, ext_, vector_bytes_;
  cairo_surface_t* surface_ = nullptr;
  cairo_t* cr_ = nullptr;
};

// The lowest point along `up` of all drawn points: where the ground grid lies.
double ground_height(const torch::Tensor& points, const Vec& up) {
  auto u = torch::tensor({up[0], up[1], up[2]}, torch::kFloat64);
  return (points.reshape({-1, 3}).to(torch::kFloat64) * u).sum(1).min().item<double>();
}

void draw_ground(cairo_t* cr, const Camera& camera, const Vec& centre, double height, double extent, const Vec& up,
                 double ox, double oy) {
  // Two horizontal axes spanning the ground plane.
  Vec a = std::abs(up[0]) < 0.9 ? Vec{1, 0, 0} : Vec{0, 0, 1};
  a = normalise(sub(a, scale(up, dot(a, up))));
  const Vec b = cross(up, a);
  const Vec origin = add(sub(centre, scale(up, dot(centre, up))), scale(up, height));
  const double step = 0.5;
  const int lines = static_cast<int>(std::ceil(extent / step));
  cairo_set_source_rgb(cr, 0.82, 0.82, 0.82);
  cairo_set_line_width(cr, 0.8);
  auto line = [&](const Vec& p, const Vec& q) {
    auto pts = camera.project(torch::tensor({p[0], p[1], p[2], q[0], q[1], q[2]}, torch::kFloat64).view({2, 3}));
    cairo_move_to(cr, ox + pts[0][0], oy + pts[0][1]);
    cairo_line_to(cr, ox + pts[1][0], oy + pts[1][1]);
  };
  for (int i = -lines; i <= lines; ++i) {
    line(add(origin, add(scale(a, i * step), scale(b, -lines * step))), add(origin, add(scale(a, i * step), scale(b, lines * step))));
    line(add(origin, add(scale(b, i * step), scale(a, -lines * step))), add(origin, add(scale(b, i * step), scale(a, lines * step))));
  }
  cairo_stroke(cr);
}

void draw_skeleton(cairo_t* cr, const Skeleton& skeleton, const Camera& camera, const torch::Tensor& joints, double ox,
                   double oy) {
  const auto points = camera.project(joints);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  cairo_set_line_width(cr, std::max(2.0, camera.panel_size / 80));
  for (size_t c = 0; c < skeleton.chains.size(); ++c) {
    const auto colour = side_colour(skeleton.chain_sides.empty() ? "centre" : skeleton.chain_sides[c]);
    cairo_set_source_rgb(cr, colour[0], colour[1], colour[2]);
    const auto& chain = skeleton.chains[c];
    cairo_move_to(cr, ox + points[chain[0]][0], oy + points[chain[0]][1]);
    for (size_t i = 1; i < chain.size(); ++i) cairo_line_to(cr, ox + points[chain[i]][0], oy + points[chain[i]][1]);
    cairo_stroke(cr);
  }
}

void draw_caption(cairo_t* cr, const std::string& text, double x, double y) {
  cairo_set_source_rgb(cr, 0, 0, 0);
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, 11);
  cairo_move_to(cr, x + 4, y + 13);
  cairo_show_text(cr, text.c_str());
}

struct Scene {
  Camera camera;
  Vec up;
  Vec centre;
  double ground, extent;
};

// One camera for everything drawn: the points of every panel.
Scene make_scene(const Skeleton& skeleton, const torch::Tensor& points, const RenderOptions& options) {
  Scene scene;
  scene.up = options.up ? *options.up : infer_up_axis(skeleton, points);
  scene.camera = fit_camera(points, scene.up, options.panel_size);
  auto flat = points.reshape({-1, 3}).to(torch::kFloat64);
  auto low = std::get<0>(flat.min(0)), high = std::get<0>(flat.max(0));
  auto mid = ((low + high) / 2).contiguous();
  scene.centre = {mid[0].item<double>(), mid[1].item<double>(), mid[2].item<double>()};
  scene.extent = (high - low).max().item<double>() / 2 + 0.5;
  scene.ground = ground_height(points, scene.up);
  return scene;
}

void draw_panel(cairo_t* cr, const Skeleton& skeleton, const Scene& scene, const torch::Tensor& joints, double x,
                double y, const std::string& caption) {
  cairo_save(cr);
  cairo_rectangle(cr, x, y, scene.camera.panel_size, scene.camera.panel_size);
  cairo_clip(cr);
  draw_ground(cr, scene.camera, scene.centre, scene.ground, scene.extent, scene.up, x, y);
  draw_skeleton(cr, skeleton, scene.camera, joints, x, y);
  if (!caption.empty()) draw_caption(cr, caption, x, y);
  cairo_restore(cr);
}

void check_motions(const torch::Tensor& motions, const Skeleton& skeleton, int index) {
  TORCH_CHECK(motions.dim() == 4 && motions.size(2) == skeleton.num_joints() && motions.size(3) == 3,
              "render expects (N, T, J, 3)");
  if (index < 0 || index >= motions.size(0))
    fail("--index " + std::to_string(index), "out of range (the file has " + std::to_string(motions.size(0)) + " sequences)");
}

}  // namespace

std::string panel_caption(const RenderOptions& options, int sample, int sequences, int frame) {
  std::ostringstream text;
  if (sample < static_cast<int>(options.frame_captions.size()) &&
      frame < static_cast<int>(options.frame_captions[sample].size()))
    text << options.frame_captions[sample][frame] << "  ";
  else if (sample < static_cast<int>(options.captions.size()))
    text << options.captions[sample] << "  ";
  if (sequences > 1) text << "#" << sample << "  ";
  text << "frame " << frame + 1;
  return text.str();
}

std::array<double, 3> side_colour(const std::string& side) {
  if (side == "left") return {0.12, 0.38, 0.85};
  if (side == "right") return {0.86, 0.22, 0.16};
  return {0.22, 0.22, 0.22};
}

std::vector<std::array<double, 2>> Camera::project(const torch::Tensor& joints) const {
  auto points = joints.to(torch::kFloat64).contiguous();
  auto accessor = points.accessor<double, 2>();
  std::vector<std::array<double, 2>> out(points.size(0));
  for (int64_t j = 0; j < points.size(0); ++j) {
    const Vec q = sub({accessor[j][0], accessor[j][1], accessor[j][2]}, position);
    const double depth = std::max(dot(q, forward), 1e-6);
    out[j] = {panel_size / 2 + focal * (dot(q, right) / depth - centre_x),
              panel_size / 2 - focal * (dot(q, up) / depth - centre_y)};
  }
  return out;
}

Camera fit_camera(const torch::Tensor& points, const std::array<double, 3>& up, double panel_size) {
  auto flat = points.reshape({-1, 3}).to(torch::kFloat64);
  auto low = std::get<0>(flat.min(0)), high = std::get<0>(flat.max(0));
  auto mid = (low + high) / 2;
  const Vec centre = {mid[0].item<double>(), mid[1].item<double>(), mid[2].item<double>()};
  const double radius = std::max(((high - low) / 2).norm().item<double>(), 0.3);
  // In front of the subject: the data's depth axis is the last one that is not up
  // (z for y-up or y-down camera data); then 30 degrees round and 15 degrees above.
  const int up_axis = std::abs(up[0]) > 0.5 ? 0 : std::abs(up[1]) > 0.5 ? 1 : 2;
  Vec depth{0, 0, 0};
  depth[up_axis == 2 ? 1 : 2] = 1.0;
  const Vec side = cross(up, depth);
  const double azimuth = 30 * M_PI / 180, elevation = 15 * M_PI / 180;
  const Vec horizontal = add(scale(depth, -std::cos(azimuth)), scale(side, std::sin(azimuth)));
  const Vec towards_camera = normalise(add(scale(horizontal, std::cos(elevation)), scale(up, std::sin(elevation))));
  const double distance = 4.0 * radius;
  Camera camera;
  camera.position = add(centre, scale(towards_camera, distance));
  camera.forward = scale(towards_camera, -1);
  camera.right = normalise(cross(camera.forward, up));
  camera.up = cross(camera.right, camera.forward);
  camera.panel_size = panel_size;
  // Fit the points' projection, not their bounding sphere (which left a walking figure small in
  // a corner): centre its box and scale it to 85% of the panel, leaving room for the caption.
  camera.focal = 0.45 * panel_size * (distance - radius) / radius;
  auto all = flat.contiguous();
  auto accessor = all.accessor<double, 2>();
  double low_x = 1e300, high_x = -1e300, low_y = 1e300, high_y = -1e300;
  for (int64_t i = 0; i < all.size(0); ++i) {
    const Vec q = sub({accessor[i][0], accessor[i][1], accessor[i][2]}, camera.position);
    const double depth = std::max(dot(q, camera.forward), 1e-6);
    const double x = dot(q, camera.right) / depth, y = dot(q, camera.up) / depth;
    low_x = std::min(low_x, x), high_x = std::max(high_x, x), low_y = std::min(low_y, y), high_y = std::max(high_y, y);
  }
  const double span = std::max(high_x - low_x, high_y - low_y);
  if (span > 1e-9) {
    camera.centre_x = (low_x + high_x) / 2;
    camera.centre_y = (low_y + high_y) / 2;
    camera.focal = 0.85 * panel_size / span;
  }
  return camera;
}

std::vector<PanelBox> grid_layout(int frames, const RenderOptions& options) {
  std::vector<PanelBox> boxes;
  const int every = std::max(options.every, 1);
  int i = 0;
  for (int frame = 0; frame < frames; frame += every, ++i)
    boxes.push_back({(i % options.columns) * options.panel_size, (i / options.columns) * options.panel_size,
                     options.panel_size, 0, frame});
  return boxes;
}

void render_grid(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions, int index,
                 const RenderOptions& options) {
  check_motions(motions, skeleton, index);
  auto motion = motions[index];  // (T, J, 3)
  const auto boxes = grid_layout(static_cast<int>(motion.size(0)), options);
  std::vector<int64_t> shown;
  for (const auto& box : boxes) shown.push_back(box.frame);
  const Scene scene = make_scene(skeleton, motion.index_select(0, torch::tensor(shown)), options);
  const int columns = std::min<int>(options.columns, boxes.size());
  const int rows = (static_cast<int>(boxes.size()) + options.columns - 1) / options.columns;
  Canvas canvas(path, columns * options.panel_size, rows * options.panel_size);
  for (const auto& box : boxes)
    draw_panel(canvas.cr(), skeleton, scene, motion[box.frame], box.x, box.y, panel_caption(options, index, static_cast<int>(motions.size(0)), box.frame));
  canvas.finish();
}

void render_overview(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions,
                     const RenderOptions& options) {
  check_motions(motions, skeleton, 0);
  const int frames = static_cast<int>(motions.size(1));
  const auto row = grid_layout(frames, RenderOptions{options.every, 1 << 20, options.panel_size, options.up, {}, {}});
  std::vector<int64_t> shown;
  for (const auto& box : row) shown.push_back(box.frame);
  const Scene scene = make_scene(skeleton, motions.index_select(1, torch::tensor(shown)), options);
  const double label_width = 110;
  Canvas canvas(path, label_width + row.size() * options.panel_size, motions.size(0) * options.panel_size);
  for (int64_t n = 0; n < motions.size(0); ++n) {
    const double y = n * options.panel_size;
    const std::string name = n < static_cast<int64_t>(options.captions.size()) ? options.captions[n] : "";
    draw_caption(canvas.cr(), name, 0, y + options.panel_size / 2 - 10);
    draw_caption(canvas.cr(), "#" + std::to_string(n), 0, y + options.panel_size / 2 + 4);
    for (const auto& box : row)
      draw_panel(canvas.cr(), skeleton, scene, motions[n][box.frame], label_width + box.x, y,
                 (n < static_cast<int64_t>(options.frame_captions.size()) ? options.frame_captions[n][box.frame] + "  " : "") +
                     "frame " + std::to_string(box.frame + 1));
  }
  canvas.finish();
}

namespace {

// Draws every frame_step-th frame of sample `index` (from frame 0) into one square image surface
// in turn and hands it to `consume`: shared by the GIF and MP4 writers.
void for_each_animation_frame(const Skeleton& skeleton, const torch::Tensor& motions, int index,
                              const RenderOptions& options, int frame_step,
                              const std::function<void(cairo_surface_t*)>& consume) {
  auto motion = motions[index];
  const Scene scene = make_scene(skeleton, motion, options);
  const int size = static_cast<int>(options.panel_size);
  cairo_surface_t* surface = cairo_image_surface_create(CAIRO_FORMAT_RGB24, size, size);
  try {
    for (int64_t frame = 0; frame < motion.size(0); frame += frame_step) {
      cairo_t* cr = cairo_create(surface);
      cairo_set_source_rgb(cr, 1, 1, 1);
      cairo_paint(cr);
      draw_panel(cr, skeleton, scene, motion[frame], 0, 0, panel_caption(options, index, static_cast<int>(motions.size(0)), static_cast<int>(frame)));
      cairo_destroy(cr);
      cairo_surface_flush(surface);
      consume(surface);
    }
  } catch (...) {
    cairo_surface_destroy(surface);
    throw;
  }
  cairo_surface_destroy(surface);
}

}  // namespace

GifTiming gif_timing(double fps) {
  require_positive(fps, "--fps");
  // Beyond this a GIF would show one frame in hundreds; no capture runs that fast.
  if (fps > 10000) fail("--fps", "a GIF cannot play " + std::to_string(fps) + " frames per second");
  const double frame_centiseconds = 100.0 / fps;
  // A GIF delay is 16 bits of centiseconds.
  if (frame_centiseconds > 65535) {
    char seconds[32];
    std::snprintf(seconds, sizeof seconds, "%g", 1 / fps);
    fail("--fps", std::string("a GIF cannot hold a frame for ") + seconds + " s (655.35 s at most)");
  }
  // The 1e-9 keeps a rate whose frames are exactly 2 cs apart (50, 100 fps) from rounding up a step.
  const int step = frame_centiseconds >= 2 ? 1 : static_cast<int>(std::ceil(2 / frame_centiseconds - 1e-9));
  return {step, step * frame_centiseconds};
}

int GifTiming::delay_centiseconds(int64_t kept_frame) const {
  const auto elapsed = [&](int64_t frames) { return std::llround(static_cast<double>(frames) * kept_frame_centiseconds); };
  return static_cast<int>(elapsed(kept_frame + 1) - elapsed(kept_frame));
}

void render_file(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions, int index, double fps,
                 const RenderOptions& options) {
  const std::string ext = extension_of(path);
  if (ext == ".gif") {
    write_gif(path, skeleton, motions, index, fps, options);
  } else if (ext == ".mp4") {
    write_mp4(path, skeleton, motions, index, fps, options);
  } else if (ext == ".png" || ext == ".svg" || ext == ".pdf") {
    render_grid(path, skeleton, motions, index, options);
  } else {
    fail(path, "unknown format (use .gif, .mp4, or a figure: .png, .svg or .pdf)");
  }
}

bool ffmpeg_available() { return std::system("command -v ffmpeg > /dev/null 2>&1") == 0; }

void write_mp4(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions, int index, double fps,
               const RenderOptions& options) {
  check_motions(motions, skeleton, index);
  require_positive(fps, "--fps");
  if (!ffmpeg_available()) fail(path, "ffmpeg is not installed, so no MP4 can be written (apt-get install ffmpeg)");
  const int size = static_cast<int>(options.panel_size);
  const std::string temp = path + ".tmp." + std::to_string(::getpid()) + ".mp4";
  char rate[32];
  std::snprintf(rate, sizeof rate, "%.6g", fps);
  const std::string command = "ffmpeg -loglevel error -y -f rawvideo -pix_fmt bgra -s " + std::to_string(size) + "x" +
                              std::to_string(size) + " -r " + rate + " -i - -pix_fmt yuv420p -f mp4 '" + temp + "'";
  FILE* pipe = popen(command.c_str(), "w");
  if (!pipe) fail(path, "cannot start ffmpeg");
  bool written = true;
  for_each_animation_frame(skeleton, motions, index, options, 1, [&](cairo_surface_t* surface) {
    const unsigned char* pixels = cairo_image_surface_get_data(surface);
    const int stride = cairo_image_surface_get_stride(surface);
    for (int y = 0; y < size && written; ++y)
      written = std::fwrite(pixels + y * stride, 4, size, pipe) == static_cast<size_t>(size);
  });
  const int status = pclose(pipe);
  if (!written || status != 0) {
    std::remove(temp.c_str());
    fail(path, "ffmpeg failed to encode the MP4");
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    std::remove(temp.c_str());
    fail(path, "cannot rename temporary file into place");
  }
}

void write_gif(const std::string& path, const Skeleton& skeleton, const torch::Tensor& motions, int index, double fps,
               const RenderOptions& options) {
  check_motions(motions, skeleton, index);
  const GifTiming timing = gif_timing(fps);
  const int size = static_cast<int>(options.panel_size);
  // A fixed 6x6x6 colour cube: enough for white, grid grey, bones and antialiasing.
  std::vector<GifColorType> colours(256, GifColorType{0, 0, 0});
  for (int i = 0; i < 216; ++i)
    colours[i] = GifColorType{static_cast<GifByteType>((i / 36) * 51), static_cast<GifByteType>(((i / 6) % 6) * 51),
                              static_cast<GifByteType>((i % 6) * 51)};
  const std::string temp = path + ".tmp." + std::to_string(::getpid());
  int error = 0;
  GifFileType* gif = EGifOpenFileName(temp.c_str(), false, &error);
  if (!gif) fail(path, std::string("cannot open for writing (") + GifErrorString(error) + ")");
  ColorMapObject* map = GifMakeMapObject(256, colours.data());
  auto abort_with = [&](const std::string& what) {
    EGifCloseFile(gif, &error);
    GifFreeMapObject(map);
    std::remove(temp.c_str());
    fail(path, what);
  };
  EGifSetGifVersion(gif, true);
  if (EGifPutScreenDesc(gif, size, size, 8, 0, map) == GIF_ERROR) abort_with("cannot write the GIF header");
  // NETSCAPE2.0: loop forever.
  const unsigned char loop[] = {1, 0, 0};
  EGifPutExtensionLeader(gif, APPLICATION_EXT_FUNC_CODE);
  EGifPutExtensionBlock(gif, 11, "NETSCAPE2.0");
  EGifPutExtensionBlock(gif, 3, loop);
  EGifPutExtensionTrailer(gif);
  std::vector<GifByteType> line(size);
  int64_t kept_frame = 0;
  for_each_animation_frame(skeleton, motions, index, options, timing.frame_step, [&](cairo_surface_t* surface) {
    GraphicsControlBlock control{};
    control.DelayTime = timing.delay_centiseconds(kept_frame++);
    control.TransparentColor = NO_TRANSPARENT_COLOR;
    GifByteType extension[4];
    const size_t length = EGifGCBToExtension(&control, extension);
    EGifPutExtension(gif, GRAPHICS_EXT_FUNC_CODE, static_cast<int>(length), extension);
    if (EGifPutImageDesc(gif, 0, 0, size, size, false, nullptr) == GIF_ERROR) abort_with("cannot write a GIF frame");
    const unsigned char* pixels = cairo_image_surface_get_data(surface);
    const int stride = cairo_image_surface_get_stride(surface);
    for (int y = 0; y < size; ++y) {
      const uint32_t* row = reinterpret_cast<const uint32_t*>(pixels + y * stride);
      for (int x = 0; x < size; ++x) {
        const int r = (row[x] >> 16) & 0xff, g = (row[x] >> 8) & 0xff, b = row[x] & 0xff;
        line[x] = static_cast<GifByteType>(((r + 25) / 51) * 36 + ((g + 25) / 51) * 6 + (b + 25) / 51);
      }
      if (EGifPutLine(gif, line.data(), size) == GIF_ERROR) abort_with("cannot write a GIF frame");
    }
  });
  GifFreeMapObject(map);
  if (EGifCloseFile(gif, &error) == GIF_ERROR) {
    std::remove(temp.c_str());
    fail(path, "cannot finish the GIF");
  }
  // giflib creates its file private (0600); a figure should be readable like the others.
  std::filesystem::permissions(temp, std::filesystem::perms::owner_read | std::filesystem::perms::owner_write |
                                         std::filesystem::perms::group_read | std::filesystem::perms::others_read);
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    std::remove(temp.c_str());
    fail(path, "cannot rename temporary file into place");
  }
}

}  // namespace posegen
