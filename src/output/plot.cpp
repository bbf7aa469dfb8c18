#include "output/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <ostream>
#include <sstream>

#include "util/chart.h"
#include "util/error.h"
#include "util/files.h"

namespace posegen {

namespace {

// A training log.csv: its header and numeric rows.
struct LogColumns {
  std::vector<std::string> names;
  std::vector<std::vector<double>> columns;
};

LogColumns read_log(const std::string& path) {
  std::ifstream in(path);
  if (!in) fail(path, "cannot be read");
  LogColumns log;
  std::string line;
  if (!std::getline(in, line)) fail(path, "is empty, not a training log");
  std::stringstream header(line);
  for (std::string name; std::getline(header, name, ',');) log.names.push_back(name);
  if (log.names.empty() || log.names.front() != "iteration") fail(path, "is not a training log (no iteration column)");
  log.columns.resize(log.names.size());
  int row = 1;
  while (std::getline(in, line)) {
    ++row;
    std::stringstream cells(line);
    size_t column = 0;
    for (std::string cell; std::getline(cells, cell, ','); ++column) {
      char* end = nullptr;
      const double value = std::strtod(cell.c_str(), &end);
      if (column >= log.names.size() || end == cell.c_str() || *end != '\0')
        fail(path, "row " + std::to_string(row) + " is not " + std::to_string(log.names.size()) + " numbers");
      log.columns[column].push_back(value);
    }
    if (column != log.names.size())
      fail(path, "row " + std::to_string(row) + " has " + std::to_string(column) + " of " +
                     std::to_string(log.names.size()) + " columns");
  }
  return log;
}

}  // namespace

std::string plot_training_logs(const std::vector<std::string>& logs, const std::vector<std::string>& labels,
                               const std::string& out) {
  if (logs.empty()) fail("plot-logs", "no logs given");
  if (!labels.empty() && labels.size() != logs.size())
    fail("--labels", std::to_string(labels.size()) + " labels for " + std::to_string(logs.size()) + " logs");
  std::vector<LogColumns> tables;
  for (const auto& log : logs) tables.push_back(read_log(log));
  // The loss columns: every column of the first log but the iteration and the speed.
  std::vector<std::string> names;
  for (const auto& name : tables.front().names)
    if (name != "iteration" && name != "iterations_per_second") names.push_back(name);
  std::vector<std::vector<Curve>> panels(names.size());
  for (size_t l = 0; l < tables.size(); ++l) {
    const auto& table = tables[l];
    for (size_t p = 0; p < names.size(); ++p) {
      const auto found = std::find(table.names.begin(), table.names.end(), names[p]);
      if (found == table.names.end()) fail(logs[l], "has no '" + names[p] + "' column");
      panels[p].push_back(Curve{labels.empty() ? logs[l] : labels[l], table.columns[0],
                                table.columns[found - table.names.begin()]});
    }
  }
  plot_curve_panels(out, names, panels);
  return "wrote " + out + " (" + std::to_string(names.size()) + " panels, " + std::to_string(logs.size()) + " runs)";
}

}  // namespace posegen
