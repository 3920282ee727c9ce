// The results row of one experiment and the paper-style table of several
// (Table I: AP, NDS and closed gap per run), as `toda run` prints it and
// bench/run_benchmark.sh collects it.
//
//   ap         nuScenes-style car mAP (mean over 0.5/1/2/4 m), in [0, 1]
//   nds        nuScenes detection score over the detector's classes
//   kitti_ap   KITTI-style AP_3D R40 at IoU 0.7 (every object easy)
//   pseudo-boxes / frame  kept teacher boxes per unlabelled frame (runs
//              with a pseudo-label stage; unset otherwise): 0 means stage 2
//              trained on background only
//   pseudo-labels AP / recall / precision  the kept boxes scored against
//              the unlabelled scans' hidden boxes (pseudo_label_quality.h;
//              runs whose dataset has them; the column only when a row has it)
//   closed gap (value - source_only) / (oracle - source_only), per metric,
//              when both references are known and the oracle beats
//              source-only (model/eval/closed_gap.h); unset otherwise.
//
// Guarantees: to_json / row_from_json round-trip every field (NaN and unset
// as null); row_from_json throws toda::data::DatasetError naming `where`
// and the key for a malformed row.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "worker/stages/pseudo_label_quality.h"
#include "worker/stages/stage_profile.h"

namespace toda::stages {

struct StageTime {
  std::string stage;    // "targetmix", "pseudo_label", "advmix", "evaluate"
  double seconds = 0;
};

struct ResultRow {
  std::string name;          // the experiment's name
  std::string description;
  double label_fraction = 0;
  std::uint64_t seed = 0;
  std::string device;
  double ap = 0;
  double nds = 0;
  double kitti_ap = 0;
  std::size_t val_frames = 0;
  std::optional<double> pseudo_boxes_per_frame;
  std::optional<PseudoLabelQuality> pseudo_label_quality;  // against the unlabelled scans' hidden boxes
  std::optional<double> closed_gap_ap;
  std::optional<double> closed_gap_nds;
  std::vector<StageTime> stage_seconds;
  std::vector<StageProfile> profiles;  // of the stages this run computed (not the skipped ones)
  double total_seconds = 0;
  std::string checkpoint;    // the evaluated model
};

nlohmann::ordered_json to_json(const ResultRow& row);
ResultRow row_from_json(const nlohmann::json& json, const std::string& where);
// Reads a results.json written by `toda run` (DatasetError naming the file).
ResultRow load_result_row(const std::string& path);
void save_result_row(const std::string& path, const ResultRow& row);

// The closed gap of `value`, or unset when any input is not finite or the
// oracle does not beat source-only.
std::optional<double> defined_closed_gap(double value, double source_only, double oracle);

// Sets the closed gaps of `row` from the two references; leaves them unset
// when the oracle does not beat source-only in a metric.
void set_closed_gaps(ResultRow& row, const ResultRow& source_only, const ResultRow& oracle);

// A Markdown table: name, labels, AP, NDS, KITTI AP_3D, closed gaps,
// pseudo-boxes per frame, wall time (AP values in percent, as the paper
// prints them).
std::string format_results_table(const std::vector<ResultRow>& rows);

}  // namespace toda::stages
