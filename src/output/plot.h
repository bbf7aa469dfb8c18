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

// Writes a Cairo surface as PNG through an atomic write; shared by every PNG writer.
void write_png_atomically(const std::string& path, cairo_surface_t* surface);

}  // namespace posegen
