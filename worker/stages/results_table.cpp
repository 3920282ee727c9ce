#include "worker/stages/results_table.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "augment/data/dataset.h"
#include "augment/data/file_io.h"
#include "model/eval/closed_gap.h"
#include "worker/stages/table_cells.h"

namespace toda::stages {
namespace {

double read_number(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.contains(key)) throw toda::data::DatasetError(where + ": results row has no '" + key + "'");
  if (j.at(key).is_null()) return std::nan("");
  if (!j.at(key).is_number()) throw toda::data::DatasetError(where + ": '" + key + "' must be a number");
  return j.at(key).get<double>();
}

std::optional<double> read_optional(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || j.at(key).is_null()) return std::nullopt;
  if (!j.at(key).is_number()) throw toda::data::DatasetError(where + ": '" + key + "' must be a number or null");
  return j.at(key).get<double>();
}

}  // namespace

std::optional<double> defined_closed_gap(double value, double source_only, double oracle) {
  if (!(std::isfinite(value) && std::isfinite(source_only) && std::isfinite(oracle)) || !(oracle > source_only)) {
    return std::nullopt;
  }
  return toda::eval::closed_gap(value, source_only, oracle);
}

nlohmann::ordered_json to_json(const ResultRow& r) {
  nlohmann::ordered_json times = nlohmann::ordered_json::array();
  for (const auto& t : r.stage_seconds) times.push_back({{"stage", t.stage}, {"seconds", t.seconds}});
  nlohmann::ordered_json profiles = nlohmann::ordered_json::array();
  for (const auto& p : r.profiles) profiles.push_back(to_json(p));
  return {{"name", r.name},
          {"description", r.description},
          {"label_fraction", r.label_fraction},
          {"seed", r.seed},
          {"device", r.device},
          {"ap", number_or_null(r.ap)},
          {"nds", number_or_null(r.nds)},
          {"kitti_ap3d_r40", number_or_null(r.kitti_ap)},
          {"val_frames", r.val_frames},
          {"pseudo_boxes_per_frame", optional_number(r.pseudo_boxes_per_frame)},
          {"pseudo_label_quality",
           r.pseudo_label_quality ? r.pseudo_label_quality->to_json() : nlohmann::ordered_json(nullptr)},
          {"closed_gap_ap", optional_number(r.closed_gap_ap)},
          {"closed_gap_nds", optional_number(r.closed_gap_nds)},
          {"stage_seconds", times},
          {"profiles", profiles},
          {"total_seconds", r.total_seconds},
          {"checkpoint", r.checkpoint}};
}

ResultRow row_from_json(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw toda::data::DatasetError(where + ": a results row must be a JSON object");
  ResultRow r;
  try {
    r.name = j.at("name").get<std::string>();
    r.description = j.value("description", "");
    r.label_fraction = read_number(j, "label_fraction", where);
    r.seed = j.value("seed", std::uint64_t{0});
    r.device = j.value("device", "");
    r.ap = read_number(j, "ap", where);
    r.nds = read_number(j, "nds", where);
    r.kitti_ap = read_number(j, "kitti_ap3d_r40", where);
    r.val_frames = j.value("val_frames", std::size_t{0});
    r.pseudo_boxes_per_frame = read_optional(j, "pseudo_boxes_per_frame", where);
    if (j.contains("pseudo_label_quality") && !j.at("pseudo_label_quality").is_null()) {
      const nlohmann::json& q = j.at("pseudo_label_quality");
      PseudoLabelQuality p;
      p.frames = q.at("frames").get<std::size_t>();
      p.kept_boxes = q.at("kept_boxes").get<std::size_t>();
      p.truth_boxes = q.at("truth_boxes").get<std::size_t>();
      p.mean_ap = read_number(q, "mean_ap", where + ": pseudo_label_quality");
      p.recall = read_number(q, "recall_2m", where + ": pseudo_label_quality");
      p.precision = read_number(q, "precision_2m", where + ": pseudo_label_quality");
      r.pseudo_label_quality = p;
    }
    r.closed_gap_ap = read_optional(j, "closed_gap_ap", where);
    r.closed_gap_nds = read_optional(j, "closed_gap_nds", where);
    if (j.contains("stage_seconds")) {
      for (const auto& t : j.at("stage_seconds")) {
        r.stage_seconds.push_back({t.at("stage").get<std::string>(), t.at("seconds").get<double>()});
      }
    }
    if (j.contains("profiles")) {
      for (const auto& p : j.at("profiles")) r.profiles.push_back(profile_from_json(p, where));
    }
    r.total_seconds = j.value("total_seconds", 0.0);
    r.checkpoint = j.value("checkpoint", "");
  } catch (const nlohmann::json::exception& e) {
    throw toda::data::DatasetError(where + ": malformed results row: " + e.what());
  }
  return r;
}

ResultRow load_result_row(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw toda::data::DatasetError(path + ": cannot read the results file");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw toda::data::DatasetError(path + ": not JSON: " + e.what());
  }
  return row_from_json(j, path);
}

void save_result_row(const std::string& path, const ResultRow& row) {
  toda::data::write_file_atomically(path, to_json(row).dump(2) + "\n");
}

void set_closed_gaps(ResultRow& row, const ResultRow& source_only, const ResultRow& oracle) {
  row.closed_gap_ap = defined_closed_gap(row.ap, source_only.ap, oracle.ap);
  row.closed_gap_nds = defined_closed_gap(row.nds, source_only.nds, oracle.nds);
}

std::string format_results_table(const std::vector<ResultRow>& rows) {
  // The pseudo-labels' quality column only when some row measured it.
  const bool quality =
      std::any_of(rows.begin(), rows.end(), [](const ResultRow& r) { return r.pseudo_label_quality.has_value(); });
  std::ostringstream s;
  s << "| run | labels | AP | NDS | KITTI AP_3D R40 | closed gap AP | closed gap NDS | pseudo-boxes / frame | "
    << (quality ? "pseudo-labels AP / recall / precision (2 m) | " : "") << "wall s |\n"
    << "|---|---|---|---|---|---|---|---|" << (quality ? "---|" : "") << "---|\n";
  for (const auto& r : rows) {
    s << "| " << r.name << " | " << labels_cell(r.label_fraction) << " | " << fixed_cell(r.ap * 100, 1) << " | "
      << fixed_cell(r.nds * 100, 1) << " | " << fixed_cell(r.kitti_ap * 100, 1) << " | " << gap_cell(r.closed_gap_ap)
      << " | " << gap_cell(r.closed_gap_nds) << " | "
      << (r.pseudo_boxes_per_frame ? fixed_cell(*r.pseudo_boxes_per_frame, 2) : "-") << " | ";
    if (quality) {
      const auto& q = r.pseudo_label_quality;
      s << (q ? fixed_cell(q->mean_ap * 100, 1) + " / " + fixed_cell(q->recall * 100, 1) + " / " +
                    fixed_cell(q->precision * 100, 1)
              : std::string("-"))
        << " | ";
    }
    s << fixed_cell(r.total_seconds, 0) << " |\n";
  }
  return s.str();
}

}  // namespace toda::stages
