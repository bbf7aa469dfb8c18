#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "evaluation/ablation.h"
#include "evaluation/evaluate.h"
#include "test_helpers.h"
#include "util/error.h"
#include "util/files.h"

using namespace posegen;

namespace {

MetricSummary interval(double mean, double ci95) {
  MetricSummary summary;
  summary.mean = mean;
  summary.ci95 = ci95;
  summary.values = {mean, mean};
  return summary;
}

// What a model's evaluation file records about the model (posegen evaluate --json).
struct Recorded {
  std::string variant;     // empty: a file from before variants were recorded
  int64_t seed = -1;       // -1: none recorded
  double accuracy = 0.8, multimodality = 3.0;
  int64_t prior_refit_components = 0;  // 0: the class prior as trained
  bool weights_averaged = false;        // sampled with the run's weight average
};

// Writes DIR/FILE.json in exactly the format `posegen evaluate --json` writes; FILE is the
// row's name or NAME-seedN.
void write_evaluation(const std::string& dir, const std::string& file, double fid, double first_frame_diversity,
                      int64_t iterations, double fid_gcn = -1, const std::string& protocol = "matched",
                      const Recorded& recorded = {}) {
  const std::string name = file;
  EvaluationResult result;
  result.source = name;
  result.metrics = {{"fid", interval(fid, 0.1)},
                    {"accuracy", interval(recorded.accuracy, 0.01)},
                    {"diversity", interval(6.5, 0.05)},
                    {"multimodality", interval(recorded.multimodality, 0.05)},
                    {"first_frame_diversity", interval(first_frame_diversity, 0.0005)}};
  if (fid_gcn >= 0) {
    result.metrics["fid_gcn"] = interval(fid_gcn, 0.1);
    result.metrics["accuracy_gcn"] = interval(0.7, 0.01);
  }
  result.confusion = torch::zeros({12, 12}, torch::kLong);
  result.settings = {{"samples", 10}, {"protocol", protocol}};
  if (name != "real") result.settings["model_iteration"] = iterations;
  if (!recorded.variant.empty()) result.settings["model_variant"] = recorded.variant;
  if (recorded.seed >= 0) result.settings["model_seed"] = recorded.seed;
  if (recorded.prior_refit_components > 0) result.settings["model_initial_prior_refit"] = recorded.prior_refit_components;
  if (recorded.weights_averaged) result.settings["model_weights"] = "average";
  write_text_atomically(dir + "/" + name + ".json", to_json(result).dump());
}

struct RowFigures {
  std::string name;
  double fid, first_frame_diversity;
  int64_t iterations;
  double fid_gcn = -1;  // -1: evaluated without the GCN recognizer
};

// A fresh folder holding one evaluation file per row.
std::string write_evaluations(const std::string& name, const std::vector<RowFigures>& rows) {
  const std::string dir = test::temp_path(name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  for (const auto& row : rows)
    write_evaluation(dir, row.name, row.fid, row.first_frame_diversity, row.iterations, row.fid_gcn);
  return dir;
}

}  // namespace

TEST(Ablation, VerdictsReadTheIntervals) {
  EXPECT_EQ(compare_verdict(interval(1.0, 0.1), interval(2.0, 0.1), true), "agrees");
  EXPECT_EQ(compare_verdict(interval(1.0, 0.6), interval(2.0, 0.6), true), "agrees in direction only");
  EXPECT_EQ(compare_verdict(interval(2.0, 0.6), interval(1.0, 0.6), true), "does not agree");
  EXPECT_EQ(compare_verdict(interval(2.0, 0.1), interval(1.0, 0.1), true), "disagrees");
  EXPECT_EQ(compare_verdict(interval(2.0, 0.1), interval(1.0, 0.1), false), "agrees");  // claimed higher
}

TEST(Ablation, TablesTheRowsAndJudgesEachClaim) {
  // The paper's pattern on FID, but (1) does not restore D here: gcn's D is the highest.
  const std::string dir = write_evaluations("ablation_ok", {{"real", 0.05, 0.0300, 0},
                                                            {"a2m", 3.0, 0.0010, 5000},
                                                            {"init", 2.9, 0.0200, 5000},
                                                            {"gcn", 2.0, 0.0250, 5000},
                                                            {"proposed", 2.05, 0.0200, 5000}});
  const AblationTable table = load_ablation(dir);
  ASSERT_EQ(table.rows.size(), 5u);
  EXPECT_EQ(table.rows.front().name, "real");
  EXPECT_EQ(table.rows.back().iterations, 5000);
  EXPECT_TRUE(table.same_budget);
  ASSERT_EQ(table.claims.size(), 3u);
  EXPECT_EQ(table.claims[0].verdict, "agrees");                    // proposed 2.05 vs a2m 3.0
  EXPECT_NE(table.claims[1].evidence.find("fid gcn 2.000 ± 0.100 < a2m 3.000 ± 0.100"), std::string::npos);
  EXPECT_EQ(table.claims[1].verdict, "agrees");                    // gcn < a2m and proposed < init
  EXPECT_EQ(table.claims[2].verdict, "disagrees");                 // gcn's D above both
  EXPECT_NE(table.claims[0].evidence.find("proposed 2.050 ± 0.100 < a2m 3.000 ± 0.100"), std::string::npos)
      << table.claims[0].evidence;

  const std::string markdown = ablation_markdown(table);
  EXPECT_NE(markdown.find("| (1)+(2) (`proposed`) | 5000 | 1 | 2.050 ± 0.100 |"), std::string::npos) << markdown;
  EXPECT_NE(markdown.find("| real vs real | - | - | 0.050 ± 0.100 |"), std::string::npos) << markdown;
  EXPECT_NE(markdown.find("one seed: the sampling interval only"), std::string::npos) << markdown;
  EXPECT_EQ(markdown.find("Extension criteria"), std::string::npos);  // no proposed-plus.json, no criteria
  EXPECT_NE(markdown.find("14.26"), std::string::npos);   // the paper's row, marked published
  EXPECT_NE(markdown.find("ACTOR | 0.120 | 0.955"), std::string::npos);
  EXPECT_EQ(markdown.find("not trained for the same number"), std::string::npos);

  const auto json = ablation_json(table);
  EXPECT_DOUBLE_EQ(json["measured"]["gcn"]["metrics"]["fid"]["mean"].get<double>(), 2.0);
  EXPECT_EQ(json["claims"][2]["verdict"], "disagrees");

  // The CLI writes both files and prints the verdicts.
  const auto written = test::run_posegen("ablation --evaluations " + dir + " --json " + dir + "/ablation.json --markdown " +
                                         dir + "/table.md");
  EXPECT_EQ(written.exit_code, 0) << written.output;
  EXPECT_NE(written.output.find("disagrees"), std::string::npos) << written.output;
  EXPECT_EQ(nlohmann::json::parse(read_file(dir + "/ablation.json")), json);
  EXPECT_EQ(read_file(dir + "/table.md"), markdown);
}

TEST(Ablation, FidClaimsAreAlsoJudgedOnTheGcnDistanceWhenEveryRowHasIt) {
  // On fid_gcn the GCN decoder lowers the distance only without (1): proposed 1.5 > init 1.2.
  std::vector<RowFigures> rows = {{"real", 0.05, 0.03, 0, 0.1},
                                  {"a2m", 3.0, 0.02, 5000, 2.0},
                                  {"init", 2.9, 0.02, 5000, 1.2},
                                  {"gcn", 2.0, 0.01, 5000, 1.0},
                                  {"proposed", 2.0, 0.02, 5000, 1.5}};
  const AblationTable table = load_ablation(write_evaluations("ablation_gcn", rows));
  ASSERT_EQ(table.claims.size(), 5u);
  EXPECT_EQ(table.claims[3].verdict, "agrees");     // proposed 1.5 < a2m 2.0
  EXPECT_EQ(table.claims[4].verdict, "disagrees");  // worst of gcn < a2m (agrees) and proposed < init (disagrees)
  EXPECT_NE(table.claims[4].evidence.find("fid_gcn proposed 1.500 ± 0.100 >= init 1.200 ± 0.100"), std::string::npos)
      << table.claims[4].evidence;
  EXPECT_NE(ablation_markdown(table).find("lower fid_gcn"), std::string::npos);
  rows[2].fid_gcn = -1;  // one row without it: only the three claims on the standard FID and D
  EXPECT_EQ(load_ablation(write_evaluations("ablation_gcn_partial", rows)).claims.size(), 3u);
}

TEST(Ablation, UnequalBudgetsAreFlagged) {
  const std::string dir = write_evaluations("ablation_budget", {{"real", 0.05, 0.03, 0},
                                                                {"a2m", 3.0, 0.02, 5000},
                                                                {"init", 2.9, 0.02, 5000},
                                                                {"gcn", 2.0, 0.01, 4500},
                                                                {"proposed", 2.0, 0.02, 5000}});
  const AblationTable table = load_ablation(dir);
  EXPECT_FALSE(table.same_budget);
  EXPECT_NE(ablation_markdown(table).find("not trained for the same number of iterations"), std::string::npos);
}

TEST(Ablation, MissingOrMalformedEvaluationsNameTheFile) {
  const std::string dir = write_evaluations(
      "ablation_bad", {{"real", 0.05, 0.03, 0}, {"a2m", 3.0, 0.02, 5000}, {"init", 2.9, 0.02, 5000}, {"gcn", 2.0, 0.01, 5000}});
  auto message_of = [&] {
    try {
      load_ablation(dir);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(message_of(), dir + "/proposed.json: missing (make it with posegen evaluate --json, or table the rest with --partial)");
  std::ofstream(dir + "/proposed.json") << "{\"metrics\": {\"fid\": {\"mean\": 1}}}";
  EXPECT_EQ(message_of().rfind(dir + "/proposed.json: not an evaluation JSON", 0), 0u) << message_of();
  std::ofstream(dir + "/proposed.json") << "{\"metrics\": {}, \"settings\": {\"model_iteration\": 1}}";
  EXPECT_EQ(message_of(), dir + "/proposed.json: has no fid");
  const auto cli = test::run_posegen("ablation --evaluations " + dir);
  EXPECT_NE(cli.exit_code, 0);
  EXPECT_NE(cli.output.find(dir + "/proposed.json: has no fid"), std::string::npos) << cli.output;
}

TEST(Ablation, RowsOfAnotherProtocolAreRefusedAndPublishedRowsFollowTheProtocol) {
  const std::vector<RowFigures> rows = {{"real", 0.05, 0.08, -1}, {"a2m", 0.9, 0.04, 100}, {"init", 0.8, 0.06, 100},
                                        {"gcn", 0.7, 0.05, 100}, {"proposed", 0.6, 0.06, 100}};
  const std::string dir = write_evaluations("protocols", rows);
  write_evaluation(dir, "gcn", 0.7, 0.05, 100, -1, "actor");
  try {
    load_ablation(dir);
    FAIL() << "rows of two protocols were tabled together";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              dir + "/gcn.json: was evaluated under protocol actor, real.json under matched: the rows do not compare");
  }
  for (const auto& row : rows) write_evaluation(dir, row.name, row.fid, row.first_frame_diversity, row.iterations, -1, "actor");
  const AblationTable actor = load_ablation(dir);
  EXPECT_EQ(actor.protocol, "actor");
  EXPECT_NE(ablation_markdown(actor).find("ACTOR's paper"), std::string::npos);
  EXPECT_NE(ablation_markdown(actor).find("| Action2Motion | 0.338 |"), std::string::npos);
  for (const auto& row : rows)
    write_evaluation(dir, row.name, row.fid, row.first_frame_diversity, row.iterations, -1, "a2m-uniform");
  const std::string uniform = ablation_markdown(load_ablation(dir));
  EXPECT_NE(uniform.find("| Action2Motion | 2.458 |"), std::string::npos) << uniform;
  EXPECT_NE(uniform.find("under the `a2m-uniform` protocol"), std::string::npos);
  // Distances to the real set are not judged on a2m-uniform; first-frame D (no real set) still is.
  const AblationTable uniform_table = load_ablation(dir);
  for (const auto& claim : uniform_table.claims) {
    const bool distance = claim.evidence.rfind("fid", 0) == 0;
    EXPECT_EQ(claim.verdict.rfind("not judged", 0) == 0, distance) << claim.claim << ": " << claim.verdict;
  }
}

TEST(Ablation, SeveralSeedsAreJudgedOnTheirSpreadAsWellAsTheSamplingInterval) {
  EXPECT_EQ(compare_verdict({interval(1.0, 0.1), interval(1.2, 0.1)}, {interval(2.0, 0.1), interval(1.8, 0.1)}, true), "agrees");
  // The means are apart and each pair of seeds is too, but one seed of each overlaps: the seeds' spans overlap.
  EXPECT_EQ(compare_verdict({interval(1.0, 0.1), interval(1.7, 0.1)}, {interval(2.0, 0.1), interval(1.85, 0.1)}, true),
            "agrees in direction only");
  EXPECT_EQ(compare_verdict({interval(2.0, 0.1), interval(2.2, 0.1)}, {interval(1.0, 0.1)}, true), "disagrees");

  // proposed beats a2m's first seed with intervals apart, but a2m's second seed is as good.
  const std::string dir = write_evaluations("ablation_seeds", {{"real", 0.05, 0.0300, 0},
                                                               {"a2m", 3.0, 0.0010, 5000},
                                                               {"init", 2.9, 0.0200, 5000},
                                                               {"gcn", 2.0, 0.0250, 5000},
                                                               {"proposed", 2.0, 0.0200, 5000}});
  EXPECT_EQ(load_ablation(dir).claims[0].verdict, "agrees");
  write_evaluation(dir, "a2m-seed2", 2.05, 0.0010, 5000);
  const AblationTable table = load_ablation(dir);
  const AblationRow& a2m = table.rows[1];
  ASSERT_EQ(a2m.sources.size(), 2u);
  EXPECT_EQ(a2m.sources[1], dir + "/a2m-seed2.json");
  EXPECT_EQ(a2m.seeds, (std::vector<int64_t>{-1, 2}));  // the name gives the second file's seed
  EXPECT_DOUBLE_EQ(a2m.metrics.at("fid").mean, 2.525);
  EXPECT_EQ(table.claims[0].verdict, "agrees in direction only");
  EXPECT_EQ(table.claims[0].fewest_seeds, 1);
  EXPECT_NE(table.claims[0].evidence.find("a2m 2.525 ± 0.100 [2.050, 3.000]"), std::string::npos) << table.claims[0].evidence;
  EXPECT_NE(ablation_markdown(table).find("| Action2Motion (`a2m`) | 5000 | 2 | 2.525 ± 0.100 [2.050, 3.000] |"),
            std::string::npos)
      << ablation_markdown(table);
  const auto json = ablation_json(table);
  EXPECT_EQ(json["measured"]["a2m"]["per_seed"]["fid"].size(), 2u);
  EXPECT_DOUBLE_EQ(json["measured"]["a2m"]["per_seed"]["fid"][1]["mean"].get<double>(), 2.05);
  EXPECT_FALSE(json["measured"]["gcn"].contains("per_seed"));
}

TEST(Ablation, SeedFilesThatContradictTheirNamesOrEachOtherAreRefused) {
  const std::vector<RowFigures> rows = {{"real", 0.05, 0.03, 0}, {"a2m", 3.0, 0.02, 5000}, {"init", 2.9, 0.02, 5000},
                                        {"gcn", 2.0, 0.01, 5000}, {"proposed", 2.0, 0.02, 5000}};
  const auto message_of = [](const std::string& dir) {
    try {
      load_ablation(dir);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  std::string dir = write_evaluations("seeds_named", rows);
  write_evaluation(dir, "a2m-seed3", 2.5, 0.02, 5000, -1, "matched", {"a2m", 2});
  EXPECT_EQ(message_of(dir), dir + "/a2m-seed3.json: is an evaluation of a model trained with seed 2, not 3");

  dir = write_evaluations("seeds_twice", rows);
  write_evaluation(dir, "a2m", 3.0, 0.02, 5000, -1, "matched", {"a2m", 2});
  write_evaluation(dir, "a2m-seed2", 2.5, 0.02, 5000);
  EXPECT_EQ(message_of(dir), dir + "/a2m-seed2.json: is training seed 2 again (also " + dir + "/a2m.json)");

  dir = write_evaluations("seeds_variant", rows);
  write_evaluation(dir, "init-seed2", 2.5, 0.02, 5000, -1, "matched", {"gcn", 2});
  EXPECT_EQ(message_of(dir), dir + "/init-seed2.json: is an evaluation of a 'gcn' model, not 'init'");

  dir = write_evaluations("seeds_budget", rows);
  write_evaluation(dir, "gcn-seed2", 2.5, 0.02, 4000);
  EXPECT_EQ(message_of(dir), dir + "/gcn-seed2.json: is of a model trained for 4000 iterations, " + dir +
                                 "/gcn.json for 5000: the seeds of one row must share the budget");
  // Names that only look like seed files are not rows: proposed-plus.json is not a proposed seed.
  dir = write_evaluations("seeds_lookalike", rows);
  write_evaluation(dir, "proposed-seedX", 2.5, 0.02, 5000);
  write_evaluation(dir, "proposed-plus", 1.0, 0.02, 5000);
  const AblationTable table = load_ablation(dir);
  EXPECT_EQ(table.rows[4].sources.size(), 1u);
  EXPECT_EQ(table.rows.back().name, "proposed-plus");
}

TEST(Ablation, PartialTablesJudgeWhatTheirRowsAllow) {
  const std::string dir = write_evaluations("ablation_partial", {{"real", 0.05, 0.0300, 0},
                                                                 {"a2m", 3.0, 0.0010, 50000},
                                                                 {"gcn", 2.0, 0.0250, 50000},
                                                                 {"proposed-plus", 1.5, 0.0200, 50000}});
  EXPECT_NE(test::run_posegen("ablation --evaluations " + dir).exit_code, 0);
  const AblationTable table = load_ablation(dir, true);
  EXPECT_EQ(table.missing, (std::vector<std::string>{"init", "proposed"}));
  ASSERT_EQ(table.claims.size(), 3u);
  EXPECT_EQ(table.claims[0].verdict, "not judged: no proposed.json");
  EXPECT_NE(table.claims[1].evidence.find("fid gcn 2.000 ± 0.100 < a2m 3.000 ± 0.100"), std::string::npos);
  EXPECT_EQ(table.claims[1].verdict, "not judged: no proposed.json, init.json (the comparisons there are: agrees)");
  EXPECT_EQ(table.claims[2].verdict, "not judged: no proposed.json (the comparisons there are: disagrees)");  // gcn's D above a2m's
  ASSERT_EQ(table.extension_bar.size(), 5u);
  EXPECT_EQ(table.extension_bar[0].verdict, "not judged: no proposed.json");
  EXPECT_EQ(table.extension_bar[1].verdict, "not met");  // accuracy 0.8
  EXPECT_EQ(table.extension_bar[2].verdict, "met");      // multimodality 3.0 against real's 3.0
  EXPECT_EQ(table.extension_bar[3].verdict, "not judged: no init.json");
  const std::string markdown = ablation_markdown(table);
  EXPECT_NE(markdown.find("Not evaluated yet (no file in this folder): `init` `proposed`."), std::string::npos) << markdown;
  // The criteria are stated with the thresholds they were judged by.
  EXPECT_NE(markdown.find("Judged by: the mean of 3 training seeds each of it, `a2m` and `proposed`; accuracy at "
                          "least 0.92 and at least `a2m`'s; multimodality within 0.3 of real's;"),
            std::string::npos) << markdown;
  EXPECT_NE(markdown.find("| extension, not the paper's (`proposed-plus`) | 50000 | 1 | 1.500 ± 0.100 |"), std::string::npos)
      << markdown;
  const auto cli = test::run_posegen("ablation --partial --evaluations " + dir);
  EXPECT_EQ(cli.exit_code, 0) << cli.output;
  EXPECT_NE(cli.output.find("Extension criteria for `proposed-plus`"), std::string::npos) << cli.output;
}

TEST(Ablation, TheExtensionBarIsMetOnlyByThreeSeedsClearOfA2mAndProposed) {
  const Recorded good{"proposed-plus", -1, 0.93, 2.6};  // accuracy 0.93, multimodality 0.1 from real's 2.5
  const std::string dir = test::temp_path("ablation_bar");
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  write_evaluation(dir, "real", 0.05, 0.08, 0, -1, "matched", {"", -1, 0.99, 2.5});
  for (const char* seed : {"", "-seed2", "-seed3"}) {
    write_evaluation(dir, std::string("a2m") + seed, 0.8, 0.05, 50000, -1, "matched", {"", -1, 0.88, 3.0});
    write_evaluation(dir, std::string("proposed") + seed, 1.2, 0.06, 50000, -1, "matched", {"", -1, 0.7, 4.8});
  }
  write_evaluation(dir, "init", 1.2, 0.063, 50000);
  write_evaluation(dir, "gcn", 0.25, 0.058, 50000);
  write_evaluation(dir, "proposed-plus", 0.30, 0.066, 50000, -1, "matched", good);
  write_evaluation(dir, "proposed-plus-seed2", 0.32, 0.065, 50000, -1, "matched", good);
  const auto verdicts = [&] {
    std::vector<std::string> out;
    for (const auto& item : load_ablation(dir).extension_bar) out.push_back(item.verdict);
    return out;
  };
  EXPECT_EQ(verdicts(), (std::vector<std::string>{"not met", "met", "met", "met", "met"}));
  // Each item names the fewest seeds among the rows it compares, not the extension's own count.
  const auto bar_line = [&](const std::string& start) {
    const std::string markdown = ablation_markdown(load_ablation(dir));
    const auto begin = markdown.find("- **" + start);
    return begin == std::string::npos ? std::string() : markdown.substr(begin, markdown.find('\n', begin) - begin);
  };
  EXPECT_NE(bar_line("accuracy").find("(its rows' fewest seeds: two;"), std::string::npos) << bar_line("accuracy");
  EXPECT_NE(bar_line("first-frame D").find("(its rows' fewest seeds: one;"), std::string::npos) << bar_line("first-frame D");
  write_evaluation(dir, "proposed-plus-seed3", 0.34, 0.064, 50000, -1, "matched", good);
  EXPECT_EQ(verdicts(), (std::vector<std::string>{"met", "met", "met", "met", "met"}));
  EXPECT_EQ(bar_line("accuracy").find("fewest seeds"), std::string::npos) << bar_line("accuracy");
  // A third seed nearly as bad as a2m: the seed range reaches a2m's, so the FID item fails.
  write_evaluation(dir, "proposed-plus-seed3", 0.65, 0.064, 50000, -1, "matched", good);
  EXPECT_EQ(verdicts().back(), "not met");
}

// A class prior refitted after training (posegen fit-prior) is a step of the recipe: such a row
// says so in its label, the JSON and the bar's heading, and a row mixing refitted and as-trained
// seeds is refused, while the refit's chosen components may differ by seed.
TEST(Ablation, RowsOfRefittedPriorsSayItAndDoNotMixWithTheTrainedOnes) {
  const std::vector<RowFigures> rows = {{"real", 0.05, 0.03, 0}, {"a2m", 3.0, 0.02, 5000}, {"init", 2.9, 0.02, 5000},
                                        {"gcn", 2.0, 0.01, 5000}, {"proposed", 2.0, 0.02, 5000}};
  std::string dir = write_evaluations("refit_rows", rows);
  write_evaluation(dir, "proposed-plus", 1.0, 0.02, 5000, -1, "matched", {"proposed-plus", 1, 0.9, 2.8, 2});
  write_evaluation(dir, "proposed-plus-seed2", 1.1, 0.02, 5000, -1, "matched", {"proposed-plus", 2, 0.9, 2.8, 3});
  const AblationTable table = load_ablation(dir);
  EXPECT_TRUE(table.rows.back().initial_prior_refitted);
  EXPECT_FALSE(table.rows[1].initial_prior_refitted);
  const std::string markdown = ablation_markdown(table);
  EXPECT_NE(markdown.find("| extension, not the paper's (`proposed-plus`), class prior refitted | 5000 | 2 |"),
            std::string::npos) << markdown;
  EXPECT_NE(markdown.find("### Extension criteria for `proposed-plus` (this project's extension, its class prior refitted"),
            std::string::npos) << markdown;
  EXPECT_EQ(ablation_json(table)["measured"]["proposed-plus"]["initial_prior_refitted"], true);
  EXPECT_FALSE(ablation_json(table)["measured"]["a2m"].contains("initial_prior_refitted"));

  write_evaluation(dir, "proposed-plus-seed3", 1.2, 0.02, 5000, -1, "matched", {"proposed-plus", 3, 0.9, 2.8, 0});
  EXPECT_ERROR_CONTAINING(load_ablation(dir), dir + "/proposed-plus-seed3.json: has its class prior as trained and " +
                                                    dir + "/proposed-plus.json a refitted one (posegen fit-prior): "
                                                          "one row is one recipe");
}

// A run's weight average (training.weight_average_decay) is a step of the recipe too: its row says
// so, and a row mixing averaged and last weights is refused.
TEST(Ablation, RowsOfAveragedWeightsSayItAndDoNotMixWithLastWeights) {
  const std::vector<RowFigures> rows = {{"real", 0.05, 0.03, 0}, {"a2m", 3.0, 0.02, 5000}, {"init", 2.9, 0.02, 5000},
                                        {"gcn", 2.0, 0.01, 5000}, {"proposed", 2.0, 0.02, 5000}};
  std::string dir = write_evaluations("averaged_rows", rows);
  write_evaluation(dir, "proposed-plus", 1.0, 0.02, 5000, -1, "matched", {"proposed-plus", 1, 0.9, 2.8, 0, true});
  write_evaluation(dir, "proposed-plus-seed2", 1.1, 0.02, 5000, -1, "matched", {"proposed-plus", 2, 0.9, 2.8, 0, true});
  const AblationTable table = load_ablation(dir);
  EXPECT_TRUE(table.rows.back().weights_averaged);
  EXPECT_FALSE(table.rows[1].weights_averaged);
  const std::string markdown = ablation_markdown(table);
  EXPECT_NE(markdown.find("| extension, not the paper's (`proposed-plus`), weights averaged | 5000 | 2 |"), std::string::npos)
      << markdown;
  EXPECT_NE(markdown.find("### Extension criteria for `proposed-plus` (this project's extension, sampled with its weights' "
                          "moving average)"),
            std::string::npos) << markdown;
  EXPECT_EQ(ablation_json(table)["measured"]["proposed-plus"]["weights_averaged"], true);
  EXPECT_FALSE(ablation_json(table)["measured"]["a2m"].contains("weights_averaged"));

  write_evaluation(dir, "proposed-plus-seed3", 1.2, 0.02, 5000, -1, "matched", {"proposed-plus", 3, 0.9, 2.8, 0, false});
  EXPECT_ERROR_CONTAINING(load_ablation(dir), dir + "/proposed-plus-seed3.json: samples with its run's last weights and " +
                                                    dir + "/proposed-plus.json with the average "
                                                          "(training.weight_average_decay): one row is one recipe");
}
