// Owns `posegen plot-logs`: several runs' loss curves overlaid (drawn by util/chart).
#pragma once
#include <string>
#include <vector>

namespace posegen {

// `posegen plot-logs`: the loss columns of several runs' log.csv overlaid, one panel per loss
// (the columns of the first log; every log must have them). Returns a one-line summary.
std::string plot_training_logs(const std::vector<std::string>& logs, const std::vector<std::string>& labels,
                               const std::string& out);

}  // namespace posegen
