// The results of one benchmark over several training seeds, summarised per
// run: the mean and spread of AP, NDS and KITTI AP_3D, the closed gap of the
// means, and every seed's AP, so that a ranking can be read against the
// seed-to-seed variance of the stage-1 teachers (bench/RESULTS.md).
//
//   mean       arithmetic mean over the seeds
//   sd         sample standard deviation (n - 1); NaN for one seed
//   closed gap (mean - mean source_only) / (mean oracle - mean source_only),
//              the gap of the means: per-seed gaps divide by a per-seed
//              oracle margin that can come close to zero
//
// Guarantees: rows are grouped by name in the order of first appearance and,
// within a row, ordered by seed; summarise_seeds throws
// std::invalid_argument naming the run when two results of one run share a
// seed (two folders of one seed would be averaged twice).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "worker/stages/results_table.h"

namespace toda::stages {

struct Spread {
  double mean = 0;
  double sd = 0;   // NaN with fewer than two finite values
  double min = 0;
  double max = 0;
  std::size_t n = 0;  // finite values that went in
};

// NaN values are left out (a run whose metric is undefined); all NaN gives
// n = 0 and NaN statistics.
Spread spread_of(const std::vector<double>& values);

struct SeedSummaryRow {
  std::string name;
  double label_fraction = 0;
  std::vector<std::uint64_t> seeds;    // ascending
  std::vector<double> ap_per_seed;     // in the order of `seeds`
  Spread ap, nds, kitti_ap, total_seconds;
  std::optional<Spread> pseudo_boxes_per_frame;  // runs with a pseudo-label stage
  std::optional<double> closed_gap_ap;           // of the means
  std::optional<double> closed_gap_nds;
};

std::vector<SeedSummaryRow> summarise_seeds(const std::vector<ResultRow>& rows);

// True when some run appears more than once (several seeds to summarise).
bool has_repeated_runs(const std::vector<ResultRow>& rows);

// Sets the closed gaps of every row from the rows named `source_only` and
// `oracle`; false (gaps left unset) when either row is missing.
bool set_closed_gaps_of_means(std::vector<SeedSummaryRow>& rows, const std::string& source_only,
                              const std::string& oracle);

// Markdown: run, labels, seeds, AP / NDS / KITTI AP_3D as mean ± sd (in
// percent), closed gaps, pseudo-boxes per frame, mean wall time, and the AP
// of each seed.
std::string format_seed_summary_table(const std::vector<SeedSummaryRow>& rows);

nlohmann::ordered_json to_json(const SeedSummaryRow& row);

}  // namespace toda::stages
