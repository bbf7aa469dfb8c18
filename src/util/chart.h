// Owns line charts drawn with Cairo, written atomically as PNG: the training loop's loss.png
// and `posegen plot-logs`. Below training and output, so both can draw.
#pragma once
#include <cairo.h>

#include <string>
#include <vector>

namespace posegen {

// One panel per series (losses have very different scales), x = iteration,
// written atomically as PNG.
void plot_loss_curves(const std::string& path, const std::vector<double>& iterations,
                      const std::vector<std::string>& names, const std::vector<std::vector<double>>& series);

// One line of a panel.
struct Curve {
  std::string label;  // shown in the panel's legend when a panel has several curves
  std::vector<double> x, y;
};
// Panels of overlaid curves, titled `names`, as PNG.
void plot_curve_panels(const std::string& path, const std::vector<std::string>& names,
                       const std::vector<std::vector<Curve>>& panels);

// Writes a Cairo surface as PNG through an atomic write; shared by every PNG writer.
void write_png_atomically(const std::string& path, cairo_surface_t* surface);

}  // namespace posegen
