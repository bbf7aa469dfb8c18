// Owns line plots drawn with Cairo: the training loss curves.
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

// `posegen plot-logs`: the loss columns of several runs' log.csv overlaid, one panel per loss
// (the columns of the first log; every log must have them). Returns a one-line summary.
std::string plot_training_logs(const std::vector<std::string>& logs, const std::vector<std::string>& labels,
                               const std::string& out);

// Writes a Cairo surface as PNG through an atomic write; shared by every PNG writer.
void write_png_atomically(const std::string& path, cairo_surface_t* surface);

}  // namespace posegen
