#include "util/chart.h"

#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <sstream>

#include "util/error.h"
#include "util/files.h"

namespace posegen {

void write_png_atomically(const std::string& path, cairo_surface_t* surface) {
  write_atomically(path, [&](std::ostream& out) {
    auto write = [](void* closure, const unsigned char* data, unsigned int length) {
      static_cast<std::ostream*>(closure)->write(reinterpret_cast<const char*>(data), length);
      return CAIRO_STATUS_SUCCESS;
    };
    if (cairo_surface_write_to_png_stream(surface, write, &out) != CAIRO_STATUS_SUCCESS)
      fail(path, "cannot encode PNG");
  });
}

void plot_loss_curves(const std::string& path, const std::vector<double>& iterations,
                      const std::vector<std::string>& names, const std::vector<std::vector<double>>& series) {
  std::vector<std::vector<Curve>> panels;
  for (const auto& values : series) panels.push_back({Curve{"", iterations, values}});
  plot_curve_panels(path, names, panels);
}

void plot_curve_panels(const std::string& path, const std::vector<std::string>& names,
                       const std::vector<std::vector<Curve>>& panels) {
  const int panel_width = 420, panel_height = 260, margin = 48;
  const int panel_count = static_cast<int>(names.size());
  const int columns = std::min(panel_count, 2), rows = (panel_count + columns - 1) / std::max(columns, 1);
  // Distinguishable on white, in this order: blue, orange, green, red, purple, brown.
  const double palette[][3] = {{0.12, 0.35, 0.75}, {0.95, 0.50, 0.05}, {0.15, 0.60, 0.20},
                               {0.80, 0.15, 0.15}, {0.55, 0.35, 0.75}, {0.55, 0.35, 0.25}};
  cairo_surface_t* surface =
      cairo_image_surface_create(CAIRO_FORMAT_RGB24, std::max(columns, 1) * panel_width, std::max(rows, 1) * panel_height);
  cairo_t* cr = cairo_create(surface);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  for (int p = 0; p < panel_count; ++p) {
    const double x0 = (p % columns) * panel_width + margin, y0 = (p / columns) * panel_height + 28;
    const double width = panel_width - margin - 16, height = panel_height - 28 - 36;
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_set_font_size(cr, 13);
    cairo_move_to(cr, x0, y0 - 10);
    cairo_show_text(cr, names[p].c_str());
    cairo_set_line_width(cr, 1);
    cairo_rectangle(cr, x0, y0, width, height);
    cairo_stroke(cr);
    const auto& curves = panels[p];
    double x_min = INFINITY, x_max = -INFINITY, y_min = INFINITY, y_max = -INFINITY;
    for (const auto& curve : curves) {
      if (curve.x.size() < 2) continue;
      x_min = std::min(x_min, curve.x.front()), x_max = std::max(x_max, curve.x.back());
      y_min = std::min(y_min, *std::min_element(curve.y.begin(), curve.y.end()));
      y_max = std::max(y_max, *std::max_element(curve.y.begin(), curve.y.end()));
    }
    if (!std::isfinite(x_min)) continue;
    x_max = std::max(x_max, x_min + 1);
    if (y_max - y_min < 1e-12) y_max = y_min + 1;
    char label[64];
    cairo_set_font_size(cr, 10);
    std::snprintf(label, sizeof label, "%.4g", y_max);
    cairo_move_to(cr, x0 - margin + 2, y0 + 10);
    cairo_show_text(cr, label);
    std::snprintf(label, sizeof label, "%.4g", y_min);
    cairo_move_to(cr, x0 - margin + 2, y0 + height);
    cairo_show_text(cr, label);
    std::snprintf(label, sizeof label, "iteration %.0f", x_max);
    cairo_move_to(cr, x0 + width - 90, y0 + height + 14);
    cairo_show_text(cr, label);
    for (size_t c = 0; c < curves.size(); ++c) {
      const auto& curve = curves[c];
      const double* colour = palette[c % 6];
      cairo_set_source_rgb(cr, colour[0], colour[1], colour[2]);
      cairo_set_line_width(cr, 1.5);
      for (size_t i = 0; i < curve.x.size() && i < curve.y.size(); ++i) {
        const double x = x0 + (curve.x[i] - x_min) / (x_max - x_min) * width;
        const double y = y0 + height - (curve.y[i] - y_min) / (y_max - y_min) * height;
        i == 0 ? cairo_move_to(cr, x, y) : cairo_line_to(cr, x, y);
      }
      cairo_stroke(cr);
      if (curves.size() > 1) {  // legend, top right
        cairo_move_to(cr, x0 + width - 110, y0 + 14 + 13 * c);
        cairo_show_text(cr, curve.label.c_str());
      }
    }
  }
  cairo_destroy(cr);
  cairo_surface_flush(surface);
  try {
    write_png_atomically(path, surface);
  } catch (...) {
    cairo_surface_destroy(surface);
    throw;
  }
  cairo_surface_destroy(surface);
}

}  // namespace posegen
