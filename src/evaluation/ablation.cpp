#include "evaluation/ablation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>

#include "util/error.h"
#include "util/files.h"

namespace posegen {
namespace {

const std::vector<std::string> kVariants = {"a2m", "init", "gcn", "proposed"};
// This project's preset, tabled after the paper's variants when its file is there.
const std::string kExtension = "proposed-plus";

std::string display_name(const std::string& row) {
  if (row == "real") return "real vs real";
  if (row == "a2m") return "Action2Motion (`a2m`)";
  if (row == "init") return "(1) initial frame (`init`)";
  if (row == "gcn") return "(2) GCN decoder (`gcn`)";
  if (row == "proposed") return "(1)+(2) (`proposed`)";
  return "extension, not the paper's (`" + row + "`)";
}

// Published figures; none of them was measured by posegen.
struct PublishedRow {
  std::string name;
  std::map<std::string, double> metrics;
};
const std::vector<PublishedRow> kPaperTable2 = {  // another feature extractor: only the ordering compares
    {"a2m", {{"fid", 14.26}, {"first_frame_diversity", 0.0208}}},
    {"init", {{"fid", 13.35}, {"first_frame_diversity", 0.0222}}},
    {"gcn", {{"fid", 10.21}, {"first_frame_diversity", 0.0092}}},
    {"proposed", {{"fid", 10.22}, {"first_frame_diversity", 0.0214}}}};
// The published rows measured with the Action2Motion evaluator under each protocol.
struct PublishedTable {
  std::string title;
  std::vector<PublishedRow> rows;
};
PublishedTable published_for(const std::string& protocol) {
  const PublishedTable actor = {
      "ACTOR's paper (Petrovich et al. 2021), HumanAct12, its protocol",
      {{"real", {{"fid", 0.020}, {"accuracy", 0.997}, {"diversity", 6.850}, {"multimodality", 2.450}}},
       {"Action2Motion", {{"fid", 0.338}, {"accuracy", 0.917}, {"diversity", 6.850}, {"multimodality", 2.511}}},
       {"ACTOR", {{"fid", 0.120}, {"accuracy", 0.955}, {"diversity", 6.840}, {"multimodality", 2.530}}}}};
  if (protocol == "actor") return actor;
  if (protocol == "a2m-uniform")
    return {"Action2Motion's paper (Guo et al. 2020), HumanAct12, uniform generated labels",
            {{"real", {{"fid", 0.092}, {"accuracy", 0.997}, {"diversity", 6.853}, {"multimodality", 2.449}}},
             {"Action2Motion", {{"fid", 2.458}, {"accuracy", 0.923}, {"diversity", 7.032}, {"multimodality", 2.870}}}}};
  // No paper reports posegen's matched protocol; ACTOR's is the nearest (labels matched too,
  // but one window of every clip instead of 3000 crops drawn with replacement).
  return {"nearest published protocol: " + actor.title + " (label-matched too, but every clip once)", actor.rows};
}

struct MetricColumn {
  std::string key, heading;
  int decimals;
};
const std::vector<MetricColumn> kColumns = {
    {"fid", "FID", 3},
    {"accuracy", "accuracy", 3},
    {"diversity", "diversity", 3},
    {"multimodality", "multimodality", 3},
    {"first_frame_diversity", "first-frame D", 4},
    {"fid_gcn", "fid_gcn", 3},
    {"accuracy_gcn", "accuracy_gcn", 3}};

std::string fixed(double value, int decimals) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  return text;
}

std::string with_interval(const MetricSummary& summary, int decimals) {
  return fixed(summary.mean, decimals) + " ± " + fixed(summary.ci95, decimals);
}

int decimals_of(const std::string& metric) {
  for (const auto& column : kColumns)
    if (column.key == metric) return column.decimals;
  return 3;
}

// The evaluation files of one variant: DIR/NAME.json first, then DIR/NAME-seedN.json by N.
std::vector<std::pair<std::string, int64_t>> seed_files(const std::string& dir, const std::string& name) {
  std::vector<std::pair<std::string, int64_t>> files;  // path, the seed its name gives (-1: none)
  const std::string plain = dir + "/" + name + ".json";
  if (std::filesystem::exists(plain)) files.emplace_back(plain, -1);
  const std::string prefix = name + "-seed";
  std::vector<std::pair<std::string, int64_t>> seeded;
  if (std::filesystem::is_directory(dir))
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      const std::string file = entry.path().filename().string();
      if (file.size() <= prefix.size() + 5 || file.rfind(prefix, 0) != 0 || file.substr(file.size() - 5) != ".json") continue;
      const std::string digits = file.substr(prefix.size(), file.size() - prefix.size() - 5);
      if (digits.empty() || digits.size() > 9 || !std::all_of(digits.begin(), digits.end(), ::isdigit)) continue;
      seeded.emplace_back(entry.path().string(), std::stoll(digits));
    }
  std::sort(seeded.begin(), seeded.end(), [](const auto& a, const auto& b) { return a.second < b.second; });
  files.insert(files.end(), seeded.begin(), seeded.end());
  return files;
}

struct EvaluationFile {
  std::map<std::string, MetricSummary> metrics;
  int64_t iterations = -1, seed = -1;
  int64_t prior_refit_components = 0;  // 0: the class prior as trained (or none)
  bool weights_averaged = false;        // the run's weight average (training.weight_average_decay)
  std::string protocol, variant;
};

EvaluationFile read_evaluation_file(const std::string& path, bool is_real) {
  EvaluationFile file;
  try {
    const auto json = nlohmann::json::parse(read_file(path));
    for (const auto& [metric, summary] : json.at("metrics").items()) {
      MetricSummary parsed;
      parsed.mean = summary.at("mean").get<double>();
      parsed.ci95 = summary.at("ci95").get<double>();
      parsed.values = summary.value("values", std::vector<double>());
      if (!std::isfinite(parsed.mean) || !std::isfinite(parsed.ci95)) fail(path, metric + " is not finite");
      file.metrics[metric] = parsed;
    }
    const auto& settings = json.at("settings");
    if (!is_real) file.iterations = settings.at("model_iteration").get<int64_t>();
    file.protocol = settings.value("protocol", "a2m-uniform");
    file.variant = settings.value("model_variant", "");  // older evaluation files lack both
    file.seed = settings.value("model_seed", int64_t{-1});
    file.prior_refit_components = settings.value("model_initial_prior_refit", int64_t{0});
    file.weights_averaged = settings.value("model_weights", std::string("last")) == "average";
  } catch (const nlohmann::json::exception& e) {
    fail(path, std::string("not an evaluation JSON: ") + e.what());
  }
  for (const char* metric : {"fid", "accuracy", "diversity", "multimodality", "first_frame_diversity"})
    if (!file.metrics.count(metric)) fail(path, std::string("has no ") + metric);
  return file;
}

// A row's summary of several training seeds: the mean of the seed means, the widest seed's interval,
// and the seed means as its values. One seed is its own summary (its replications stay its values).
MetricSummary combine_seeds(const std::vector<MetricSummary>& seeds) {
  if (seeds.size() == 1) return seeds.front();
  MetricSummary combined;
  double sum = 0;
  for (const auto& seed : seeds) {
    sum += seed.mean;
    combined.ci95 = std::max(combined.ci95, seed.ci95);
    combined.values.push_back(seed.mean);
  }
  combined.mean = sum / static_cast<double>(seeds.size());
  return combined;
}

// One row from its files, one per training seed (`files` is not empty).
AblationRow read_row(const std::string& name, const std::vector<std::pair<std::string, int64_t>>& files) {
  AblationRow row;
  row.name = name;
  std::vector<EvaluationFile> parsed;
  for (const auto& [path, named_seed] : files) {
    EvaluationFile file = read_evaluation_file(path, name == "real");
    if (!file.variant.empty() && name != "real" && file.variant != name)
      fail(path, "is an evaluation of a '" + file.variant + "' model, not '" + name + "'");
    if (named_seed >= 0 && file.seed >= 0 && file.seed != named_seed)
      fail(path, "is an evaluation of a model trained with seed " + std::to_string(file.seed) + ", not " +
                     std::to_string(named_seed));
    const int64_t seed = file.seed >= 0 ? file.seed : named_seed;
    for (size_t i = 0; i < row.sources.size(); ++i)
      if (seed >= 0 && row.seeds[i] == seed)
        fail(path, "is training seed " + std::to_string(seed) + " again (also " + row.sources[i] + ")");
    if (!parsed.empty() && file.iterations != parsed.front().iterations)
      fail(path, "is of a model trained for " + std::to_string(file.iterations) + " iterations, " + row.sources.front() +
                     " for " + std::to_string(parsed.front().iterations) + ": the seeds of one row must share the budget");
    // A refit is a step of the recipe; its number of components may differ by seed (it is chosen on held-out clips).
    if (!parsed.empty() && (file.prior_refit_components > 0) != (parsed.front().prior_refit_components > 0))
      fail(path, file.prior_refit_components > 0
                     ? "has a class prior refitted after training (posegen fit-prior) and " + row.sources.front() +
                           " has its prior as trained: one row is one recipe"
                     : "has its class prior as trained and " + row.sources.front() +
                           " a refitted one (posegen fit-prior): one row is one recipe");
    if (!parsed.empty() && file.weights_averaged != parsed.front().weights_averaged)
      fail(path, std::string(file.weights_averaged ? "samples with its run's weight average" : "samples with its run's last weights") +
                     " and " + row.sources.front() + (file.weights_averaged ? " with its last weights" : " with the average") +
                     " (training.weight_average_decay): one row is one recipe");
    if (!parsed.empty() && file.protocol != parsed.front().protocol)
      fail(path, "was evaluated under protocol " + file.protocol + ", " + row.sources.front() + " under " +
                     parsed.front().protocol);
    row.sources.push_back(path);
    row.seeds.push_back(seed);
    parsed.push_back(std::move(file));
  }
  row.iterations = parsed.front().iterations;
  row.protocol = parsed.front().protocol;
  row.initial_prior_refitted = parsed.front().prior_refit_components > 0;
  row.weights_averaged = parsed.front().weights_averaged;
  for (const auto& entry : parsed.front().metrics) {
    const std::string& metric = entry.first;
    std::vector<MetricSummary> seeds;
    for (const auto& file : parsed)
      if (file.metrics.count(metric)) seeds.push_back(file.metrics.at(metric));
    if (seeds.size() != parsed.size()) continue;  // a metric only some seeds have is not the row's
    row.metrics[metric] = combine_seeds(seeds);
    row.per_seed[metric] = std::move(seeds);
  }
  return row;
}

// Whether every row (real included) was evaluated with the GCN recognizer.
bool every_row_has_gcn_metrics(const AblationTable& table) {
  for (const auto& row : table.rows)
    if (!row.metrics.count("fid_gcn") || !row.metrics.count("accuracy_gcn")) return false;
  return true;
}

const AblationRow* find_row(const AblationTable& table, const std::string& name) {
  for (const auto& row : table.rows)
    if (row.name == name) return &row;
  return nullptr;
}

int seed_count(const AblationRow& row) { return static_cast<int>(row.sources.size()); }

// "0.417 ± 0.010" for one seed; "0.417 ± 0.012 [0.401, 0.433]" (the seeds' mean, the widest
// seed's interval, the seeds' range) for several.
std::string describe(const AblationRow& row, const std::string& metric, int decimals) {
  const auto& seeds = row.per_seed.at(metric);
  std::string text = with_interval(row.metrics.at(metric), decimals);
  if (seeds.size() < 2) return text;
  const auto [low, high] = std::minmax_element(seeds.begin(), seeds.end(),
                                               [](const MetricSummary& a, const MetricSummary& b) { return a.mean < b.mean; });
  return text + " [" + fixed(low->mean, decimals) + ", " + fixed(high->mean, decimals) + "]";
}

const std::string kNotJudgedUniform =
    "not judged: under a2m-uniform even real motions relabelled uniformly score FID about 2";

// Verdicts from best to worst; a claim made of several comparisons takes its worst.
const std::vector<std::string> kVerdicts = {"agrees", "agrees in direction only", "does not agree", "disagrees"};

struct Comparison {
  std::string lower, higher;  // the claim: lower's metric < higher's metric
  std::string metric;
};

// The rows a claim needs that the table lacks, as "not judged: no a.json, b.json".
std::string missing_rows(const AblationTable& table, const std::vector<std::string>& names) {
  std::string missing;
  for (size_t i = 0; i < names.size(); ++i)
    if (!find_row(table, names[i]) && std::find(names.begin(), names.begin() + i, names[i]) == names.begin() + i)
      missing += (missing.empty() ? "" : ", ") + names[i] + ".json";
  return missing.empty() ? "" : "not judged: no " + missing;
}

ClaimVerdict judge(const AblationTable& table, const std::string& claim, const std::vector<Comparison>& comparisons) {
  ClaimVerdict verdict{claim, kVerdicts.front(), "", 0};
  std::vector<std::string> needed;
  for (const auto& comparison : comparisons) needed.insert(needed.end(), {comparison.lower, comparison.higher});
  const std::string missing = missing_rows(table, needed);
  verdict.fewest_seeds = std::numeric_limits<int>::max();
  for (const auto& comparison : comparisons) {
    if (!find_row(table, comparison.lower) || !find_row(table, comparison.higher)) continue;  // in `missing`
    const AblationRow& lower_row = *find_row(table, comparison.lower);
    const AblationRow& higher_row = *find_row(table, comparison.higher);
    const std::string one = compare_verdict(lower_row.per_seed.at(comparison.metric),
                                            higher_row.per_seed.at(comparison.metric), true);
    const auto rank = [](const std::string& v) { return std::find(kVerdicts.begin(), kVerdicts.end(), v) - kVerdicts.begin(); };
    if (rank(one) > rank(verdict.verdict)) verdict.verdict = one;
    verdict.fewest_seeds = std::min({verdict.fewest_seeds, seed_count(lower_row), seed_count(higher_row)});
    const int decimals = decimals_of(comparison.metric);
    if (!verdict.evidence.empty()) verdict.evidence += "; ";
    verdict.evidence += comparison.metric + " " + comparison.lower + " " + describe(lower_row, comparison.metric, decimals) +
                        (lower_row.metrics.at(comparison.metric).mean < higher_row.metrics.at(comparison.metric).mean
                             ? " < "
                             : " >= ") +
                        comparison.higher + " " + describe(higher_row, comparison.metric, decimals) + " (claimed <: " + one + ")";
  }
  if (!missing.empty()) {  // a partial table: say how the comparisons it has read, but judge nothing
    verdict.verdict = verdict.evidence.empty() ? missing : missing + " (the comparisons there are: " + verdict.verdict + ")";
    verdict.fewest_seeds = 0;
  }
  return verdict;
}

// The extension criteria for the extension preset, item by item.
std::vector<ClaimVerdict> judge_extension_bar(const AblationTable& table) {
  const ExtensionCriteria criteria;
  const std::string name = kExtension;
  const AblationRow* plus = find_row(table, name);
  if (!plus) return {};
  std::vector<ClaimVerdict> bar;
  const auto item = [&](const std::string& text, const std::vector<std::string>& needed, auto&& decide) {
    ClaimVerdict verdict{text, missing_rows(table, needed), "", 0};
    if (verdict.verdict.empty()) {
      verdict.fewest_seeds = seed_count(*plus);
      for (const auto& other : needed)  // real has no training seeds
        if (other != "real") verdict.fewest_seeds = std::min(verdict.fewest_seeds, seed_count(*find_row(table, other)));
      const bool met = decide(verdict.evidence);
      verdict.verdict = met ? "met" : "not met";
    }
    bar.push_back(verdict);
  };
  const auto mean = [&](const std::string& row, const std::string& metric) { return find_row(table, row)->metrics.at(metric).mean; };
  item("mean of " + std::to_string(criteria.seeds) + " seeds each of proposed-plus, a2m and proposed", {"a2m", "proposed"},
       [&](std::string& evidence) {
    evidence = "seeds: proposed-plus " + std::to_string(seed_count(*plus)) + ", a2m " +
               std::to_string(seed_count(*find_row(table, "a2m"))) + ", proposed " +
               std::to_string(seed_count(*find_row(table, "proposed")));
    return seed_count(*plus) >= criteria.seeds && seed_count(*find_row(table, "a2m")) >= criteria.seeds &&
           seed_count(*find_row(table, "proposed")) >= criteria.seeds;
  });
  item("accuracy at least " + fixed(criteria.min_accuracy, 2) + " and at least a2m's", {"a2m"}, [&](std::string& evidence) {
    evidence = "accuracy proposed-plus " + describe(*plus, "accuracy", 3) + ", a2m " + describe(*find_row(table, "a2m"), "accuracy", 3);
    return mean(name, "accuracy") >= criteria.min_accuracy && mean(name, "accuracy") >= mean("a2m", "accuracy");
  });
  item("multimodality within " + fixed(criteria.max_multimodality_gap, 1) + " of real's", {"real"}, [&](std::string& evidence) {
    const double gap = std::abs(mean(name, "multimodality") - mean("real", "multimodality"));
    evidence = "multimodality proposed-plus " + describe(*plus, "multimodality", 3) + ", real " +
               describe(*find_row(table, "real"), "multimodality", 3) + " (" + fixed(gap, 3) + " apart)";
    return gap <= criteria.max_multimodality_gap;
  });
  item("first-frame D at least init's", {"init"}, [&](std::string& evidence) {
    evidence = "first-frame D proposed-plus " + describe(*plus, "first_frame_diversity", 4) + ", init " +
               describe(*find_row(table, "init"), "first_frame_diversity", 4);
    return mean(name, "first_frame_diversity") >= mean("init", "first_frame_diversity");
  });
  item("FID below a2m's and proposed's, seed ranges apart", {"a2m", "proposed"}, [&](std::string& evidence) {
    const ClaimVerdict fid = judge(table, "", {{name, "a2m", "fid"}, {name, "proposed", "fid"}});
    evidence = fid.evidence;
    return fid.verdict == "agrees";
  });
  if (table.protocol == "a2m-uniform") bar.back().verdict = kNotJudgedUniform;
  return bar;
}

}  // namespace

std::string compare_verdict(const std::vector<MetricSummary>& a, const std::vector<MetricSummary>& b, bool claim_a_lower) {
  if (a.empty() || b.empty()) fail("ablation", "a comparison needs at least one seed a side");
  // The span of every seed's interval: two sides are apart when their spans do not overlap.
  const auto span = [](const std::vector<MetricSummary>& seeds) {
    double low = std::numeric_limits<double>::infinity(), high = -low;
    for (const auto& seed : seeds) {
      low = std::min(low, seed.mean - seed.ci95);
      high = std::max(high, seed.mean + seed.ci95);
    }
    return std::make_pair(low, high);
  };
  const double mean_a = combine_seeds(a).mean, mean_b = combine_seeds(b).mean;
  const double margin = claim_a_lower ? mean_b - mean_a : mean_a - mean_b;  // > 0: the claim's direction
  const auto [a_low, a_high] = span(a);
  const auto [b_low, b_high] = span(b);
  const bool apart = a_high < b_low || b_high < a_low;
  if (margin > 0) return apart ? "agrees" : "agrees in direction only";
  return apart ? "disagrees" : "does not agree";
}

std::string compare_verdict(const MetricSummary& a, const MetricSummary& b, bool claim_a_lower) {
  return compare_verdict(std::vector<MetricSummary>{a}, std::vector<MetricSummary>{b}, claim_a_lower);
}

AblationTable load_ablation(const std::string& evaluations_dir, bool partial) {
  AblationTable table;
  const std::string real = evaluations_dir + "/real.json";
  if (!std::filesystem::exists(real)) fail(real, "missing (make it with posegen evaluate --json)");
  table.rows.push_back(read_row("real", {{real, -1}}));
  table.protocol = table.rows.front().protocol;
  std::vector<std::string> names = kVariants;
  names.push_back(kExtension);
  for (const auto& variant : names) {
    const auto files = seed_files(evaluations_dir, variant);
    if (files.empty()) {
      if (variant == kExtension) continue;  // optional
      const std::string path = evaluations_dir + "/" + variant + ".json";
      if (!partial) fail(path, "missing (make it with posegen evaluate --json, or table the rest with --partial)");
      table.missing.push_back(variant);
      continue;
    }
    table.rows.push_back(read_row(variant, files));
  }
  for (const auto& row : table.rows) {
    if (row.name != "real" && table.rows.size() > 1 && row.iterations != table.rows[1].iterations) table.same_budget = false;
    if (row.protocol != table.protocol)
      fail(row.sources.front(), "was evaluated under protocol " + row.protocol + ", real.json under " + table.protocol +
                                    ": the rows do not compare");
  }
  table.claims = {
      judge(table, "(1,2) beats A2M (lower FID)", {{"proposed", "a2m", "fid"}}),
      judge(table, "the GCN decoder lowers FID (with and without (1))", {{"gcn", "a2m", "fid"}, {"proposed", "init", "fid"}}),
      judge(table, "(2) loses first-frame diversity and (1) restores it",
            {{"gcn", "a2m", "first_frame_diversity"}, {"gcn", "proposed", "first_frame_diversity"}}),
  };
  // The paper states its FID claims on its own distance (fid_gcn here), so when every row has it
  // they are judged on it too.
  if (every_row_has_gcn_metrics(table)) {
    table.claims.push_back(judge(table, "(1,2) beats A2M on the paper's distance (lower fid_gcn)",
                                 {{"proposed", "a2m", "fid_gcn"}}));
    table.claims.push_back(judge(table, "the GCN decoder lowers fid_gcn (with and without (1))",
                                 {{"gcn", "a2m", "fid_gcn"}, {"proposed", "init", "fid_gcn"}}));
  }
  // Under a2m-uniform, real motions given uniform labels score FID about 2, the level of every
  // row, so a distance to the real set says nothing about which model is better there.
  if (table.protocol == "a2m-uniform")
    for (auto& claim : table.claims)
      if (claim.evidence.rfind("fid", 0) == 0) claim.verdict = kNotJudgedUniform;
  table.extension_bar = judge_extension_bar(table);
  return table;
}

nlohmann::json ablation_json(const AblationTable& table) {
  const auto summary_json = [](const MetricSummary& summary) {
    return nlohmann::json{{"mean", summary.mean}, {"ci95", summary.ci95}, {"values", summary.values}};
  };
  nlohmann::json rows = nlohmann::json::object();
  for (const auto& row : table.rows) {
    nlohmann::json metrics = nlohmann::json::object(), per_seed = nlohmann::json::object();
    for (const auto& [name, summary] : row.metrics) {
      metrics[name] = summary_json(summary);
      for (const auto& seed : row.per_seed.at(name)) per_seed[name].push_back(summary_json(seed));
    }
    rows[row.name] = {{"sources", row.sources}, {"seeds", row.seeds}, {"metrics", metrics}};
    if (row.initial_prior_refitted) rows[row.name]["initial_prior_refitted"] = true;
    if (row.weights_averaged) rows[row.name]["weights_averaged"] = true;
    if (row.sources.size() > 1) rows[row.name]["per_seed"] = per_seed;
    if (row.iterations >= 0) rows[row.name]["iterations"] = row.iterations;
  }
  auto published = [](const std::vector<PublishedRow>& list) {
    nlohmann::json out = nlohmann::json::object();
    for (const auto& row : list) out[row.name] = row.metrics;
    return out;
  };
  auto verdicts = [](const std::vector<ClaimVerdict>& list) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& claim : list)
      out.push_back({{"claim", claim.claim}, {"verdict", claim.verdict}, {"evidence", claim.evidence},
                     {"fewest_seeds", claim.fewest_seeds}});
    return out;
  };
  const PublishedTable literature = published_for(table.protocol);
  nlohmann::json json = {
      {"measured", rows},
      {"protocol", table.protocol},
      {"same_budget", table.same_budget},
      {"missing", table.missing},
      {"interval", "mean +- 1.96 * std / sqrt(replications); several seeds: the seeds' mean, the widest seed's "
                   "interval, and per_seed"},
      {"published", {{"paper_table2 (another feature extractor; ordering only)", published(kPaperTable2)},
                     {literature.title, published(literature.rows)}}},
      {"claims", verdicts(table.claims)}};
  if (!table.extension_bar.empty()) json["extension_bar"] = verdicts(table.extension_bar);
  return json;
}

std::string ablation_markdown(const AblationTable& table) {
  std::ostringstream out;
  const bool has_gcn = every_row_has_gcn_metrics(table);
  const auto shown = [&](const MetricColumn& column) { return has_gcn || column.key.find("_gcn") == std::string::npos; };
  out << "### Measured here under the `" << table.protocol
      << "` protocol (mean ± 95% interval over the replications; a row of several training seeds gives the seeds' "
         "mean ± the widest seed's interval [the lowest and highest seed])\n\n| row | iterations | seeds |";
  for (const auto& column : kColumns)
    if (shown(column)) out << " " << column.heading << " |";
  out << "\n| --- | --- | --- |";
  for (const auto& column : kColumns)
    if (shown(column)) out << " --- |";
  out << "\n";
  for (const auto& row : table.rows) {
    out << "| " << display_name(row.name) << (row.weights_averaged ? ", weights averaged" : "")
        << (row.initial_prior_refitted ? ", class prior refitted" : "") << " | "
        << (row.iterations < 0 ? std::string("-") : std::to_string(row.iterations))
        << " | " << (row.name == "real" ? std::string("-") : std::to_string(row.sources.size())) << " |";
    for (const auto& column : kColumns)
      if (shown(column)) out << " " << describe(row, column.key, column.decimals) << " |";
    out << "\n";
  }
  if (!table.missing.empty()) {
    out << "\nNot evaluated yet (no file in this folder):";
    for (const auto& name : table.missing) out << " `" << name << "`";
    out << ".\n";
  }
  if (!table.same_budget) out << "\n**The variants were not trained for the same number of iterations, so this is not a fair comparison.**\n";

  out << "\n### Published, not measured here\n\nThe paper's Table 2 (its distance on another feature extractor, so only the ordering compares):\n\n"
         "| variant | FID | first-frame D |\n| --- | --- | --- |\n";
  for (const auto& row : kPaperTable2)
    out << "| " << display_name(row.name) << " | " << fixed(row.metrics.at("fid"), 2) << " | "
        << fixed(row.metrics.at("first_frame_diversity"), 4) << " |\n";
  const PublishedTable literature = published_for(table.protocol);
  out << "\nOn the same Action2Motion evaluator, " << literature.title << ":\n\n"
      << "| model | FID | accuracy | diversity | multimodality |\n| --- | --- | --- | --- | --- |\n";
  for (const auto& row : literature.rows)
    out << "| " << row.name << " | " << fixed(row.metrics.at("fid"), 3) << " | " << fixed(row.metrics.at("accuracy"), 3)
        << " | " << fixed(row.metrics.at("diversity"), 3) << " | " << fixed(row.metrics.at("multimodality"), 3) << " |\n";

  const auto seeds_note = [](const ClaimVerdict& claim) {
    return claim.fewest_seeds == 1 ? std::string(
                                         " (a row of one seed: the sampling interval only, not the spread between training runs)")
                                   : std::string();
  };
  // The bar asks for the mean of 3 seeds, so a bar item resting on fewer says how many it had.
  const auto bar_seeds_note = [](const ClaimVerdict& item) {
    if (item.fewest_seeds != 1 && item.fewest_seeds != 2) return std::string();
    return std::string(" (its rows' fewest seeds: ") + (item.fewest_seeds == 1 ? "one" : "two") +
           "; the criteria ask for the mean of " + std::to_string(ExtensionCriteria{}.seeds) + ")";
  };
  out << "\n### The paper's claims against these measurements\n\n"
         "\"agrees\": the difference has the claimed sign and the two 95% intervals do not overlap; "
         "\"agrees in direction only\": the sign is right but the intervals overlap; "
         "\"does not agree\": the wrong sign, intervals overlapping; \"disagrees\": the wrong sign, intervals apart. "
         "With several seeds a row, the sign is the seeds' means' and \"apart\" needs every seed's interval of one "
         "row apart from every seed's interval of the other.\n\n";
  for (const auto& claim : table.claims)
    out << "- **" << claim.claim << "**: " << claim.verdict << seeds_note(claim) << "."
        << (claim.evidence.empty() ? "" : " " + claim.evidence + ".") << "\n";
  if (!table.extension_bar.empty()) {
    const AblationRow* extension = find_row(table, kExtension);
    out << "\n### Extension criteria for `" << kExtension << "` (this project's extension"
        << (extension && extension->weights_averaged ? ", sampled with its weights' moving average" : "")
        << (extension && extension->initial_prior_refitted ? ", its class prior refitted after training by `posegen fit-prior`"
                                                           : "")
        << ")\n\n" << describe_extension_criteria(ExtensionCriteria{}) << "\n\n";
    for (const auto& item : table.extension_bar)
      out << "- **" << item.claim << "**: " << item.verdict
          << bar_seeds_note(item) << "."
          << (item.evidence.empty() ? "" : " " + item.evidence + ".") << "\n";
  }
  return out.str();
}

std::string describe_extension_criteria(const ExtensionCriteria& criteria) {
  return "Judged by: the mean of " + std::to_string(criteria.seeds) +
         " training seeds each of it, `a2m` and `proposed`; accuracy at least " + fixed(criteria.min_accuracy, 2) +
         " and at least `a2m`'s; multimodality within " + fixed(criteria.max_multimodality_gap, 1) +
         " of real's; first-frame D at least `init`'s; FID below `a2m`'s and `proposed`'s, with the seed ranges apart.";
}

std::string write_ablation(const std::string& evaluations_dir, const std::string& json_path,
                           const std::string& markdown_path, bool partial) {
  const AblationTable table = load_ablation(evaluations_dir, partial);
  if (!json_path.empty()) write_text_atomically(json_path, ablation_json(table).dump(2) + "\n");
  if (!markdown_path.empty()) write_text_atomically(markdown_path, ablation_markdown(table));
  std::string summary = "ablation of " + std::to_string(table.rows.size() - 1) + " variants:";
  for (const auto& claim : table.claims) summary += " [" + claim.claim + ": " + claim.verdict + "]";
  for (const auto& item : table.extension_bar) summary += " [extension criteria, " + item.claim + ": " + item.verdict + "]";
  return summary;
}

}  // namespace posegen
