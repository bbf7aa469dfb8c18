// `posegen plot-logs`, callable from tests.
#pragma once
#include <string>
#include <vector>

namespace posegen::cli {

// The loss columns of several runs' log.csv overlaid, one panel per loss (the columns of the
// first log; every log must have them), as a PNG. Returns a one-line summary.
std::string plot_training_logs(const std::vector<std::string>& logs, const std::vector<std::string>& labels,
                               const std::string& out);

}  // namespace posegen::cli
