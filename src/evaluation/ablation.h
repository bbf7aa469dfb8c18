// Owns the ablation table: the real row and the four variants'
// `posegen evaluate --json` files (one per training seed), laid beside the published rows,
// and a verdict on each of the paper's claims read off the measured 95% intervals and the
// spread between seeds, plus the extension criteria for this project's own preset, so the
// README's "agree or not" statements come from the numbers, not from a person.
#pragma once
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "evaluation/evaluate.h"

namespace posegen {

struct AblationRow {
  std::string name;                  // real, a2m, init, gcn, proposed, proposed-plus
  std::vector<std::string> sources;  // one evaluation file per training seed (real: one)
  std::vector<int64_t> seeds;        // each file's training seed; -1 where the file predates recording it
  int64_t iterations = -1;  // the model's training iterations (-1 for real); every seed's
  std::string protocol;     // the evaluation protocol (files from before protocols existed: a2m-uniform)
  // Its models' class prior was refitted after training (posegen fit-prior): every seed's or none.
  bool initial_prior_refitted = false;
  // Its models sample with their run's weight average (training.weight_average_decay): every seed's or none.
  bool weights_averaged = false;
  // fid, accuracy, diversity, multimodality, first_frame_diversity, ...: one summary per seed,
  // in the order of `sources`.
  std::map<std::string, std::vector<MetricSummary>> per_seed;
  // The row's figure: the one seed's summary, or for several the mean of the seeds' means with
  // the widest seed's interval (the seed range is in per_seed).
  std::map<std::string, MetricSummary> metrics;
};

// One of the paper's claims, as a chain of "row A's metric is lower (or higher) than row B's";
// also one item of the extension criteria.
struct ClaimVerdict {
  std::string claim;
  std::string verdict;   // claims: agrees | agrees in direction only | does not agree | disagrees | not judged: ...
                         // bar: met | not met | not judged: ...
  std::string evidence;  // the compared means and intervals, one clause per comparison
  int fewest_seeds = 0;  // the fewest seeds among the rows compared (0: not judged)
};

// What this project's extension preset must show against the paper's rows to count as an
// improvement: each a threshold, so the table states the criteria it judged by.
struct ExtensionCriteria {
  int seeds = 3;                     // training seeds each of the extension, a2m and proposed
  double min_accuracy = 0.92;        // and at least a2m's
  double max_multimodality_gap = 0.3;  // from real's
  // Besides: first-frame D at least init's; FID below a2m's and proposed's, seed ranges apart.
};
std::string describe_extension_criteria(const ExtensionCriteria& criteria);

struct AblationTable {
  std::vector<AblationRow> rows;  // real first, then the variants in ablation order, then the extension
  std::vector<ClaimVerdict> claims;
  std::vector<ClaimVerdict> extension_bar;  // the extension criteria for proposed-plus, when its file is there
  std::vector<std::string> missing;         // variants without an evaluation file (partial tables only)
  bool same_budget = true;  // every variant trained for the same iterations
  std::string protocol;     // every row's; rows of different protocols are refused
};

// Reads DIR/real.json and, for each of a2m, init, gcn, proposed and (optional) proposed-plus,
// DIR/VARIANT.json plus any DIR/VARIANT-seedN.json (more training seeds of the same variant);
// each file comes from posegen evaluate --json. A malformed file, one of another protocol than
// real.json, a file whose recorded variant or seed contradicts its name, two files of one training
// seed, seeds of one variant at different budgets, or a row mixing models with a refitted class
// prior and models without: an Error naming the file. A missing variant
// is an Error too, unless `partial`: then its claims read "not judged".
AblationTable load_ablation(const std::string& evaluations_dir, bool partial = false);

// How a measured difference reads against a claimed direction: "agrees" only when the 95%
// intervals are apart, "in direction only" when they overlap. With several seeds a side, the
// direction is that of the seeds' mean, and "apart" needs every seed's interval of one side apart
// from every seed's interval of the other, so the verdict rests on the spread between training
// runs as well as on the sampling interval. One seed each: the plain interval rule.
std::string compare_verdict(const std::vector<MetricSummary>& a, const std::vector<MetricSummary>& b, bool claim_a_lower);
std::string compare_verdict(const MetricSummary& a, const MetricSummary& b, bool claim_a_lower);

nlohmann::json ablation_json(const AblationTable& table);  // rows, published rows, claims, bar
std::string ablation_markdown(const AblationTable& table);  // tables, claim verdicts, bar

// `posegen ablation`: load, then write JSON and markdown atomically; returns a summary line.
std::string write_ablation(const std::string& evaluations_dir, const std::string& json_path,
                           const std::string& markdown_path, bool partial = false);

}  // namespace posegen
