#include "client/sensor_command.h"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>

#include "augment/data/dataset_registry.h"
#include "augment/data/sensor_inference.h"
#include "augment/data/sensor_model_writer.h"
#include "client/png_image.h"
#include "client/sensor_evidence_plot.h"

namespace toda::client {

namespace {

constexpr double kDeg = M_PI / 180.0;

struct SensorInferOptions {
  std::string format;
  std::string root;
  std::string split;
  std::string version;
  std::string out;
  std::string evidence;
  std::string name = "inferred";
  int scans = 20;
  bool json = false;
};

std::string fixed(double v, int digits) {
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

// (quantity, value, confidence) rows for the table, the YAML comment and the JSON.
struct Row {
  std::string quantity, value;
  double confidence;
};

std::vector<Row> summary_rows(const data::SensorInference& r) {
  const data::SensorModel& m = r.model;
  const Eigen::Vector3d t = m.mount.translation();
  const Eigen::Matrix3d R = m.mount.linear();
  const double pitch = std::asin(std::clamp(-R(2, 0), -1.0, 1.0)), roll = std::atan2(R(2, 1), R(2, 2));
  double smallest = 1e9;
  for (int b = 1; b < m.beams(); ++b) smallest = std::min(smallest, m.inclination(b - 1) - m.inclination(b));
  return {{"beams", std::to_string(m.beams()), r.confidence.beams},
          {"inclinations (deg)", fixed(m.vfov_max() / kDeg, 3) + " .. " + fixed(m.vfov_min() / kDeg, 3) +
                                     ", smallest spacing " + fixed(smallest / kDeg, 3),
           r.confidence.inclinations},
          {"mount height (m)", fixed(m.mount_height(), 3), r.confidence.mount},
          {"mount x, y (m)", fixed(t.x(), 3) + ", " + fixed(t.y(), 3), r.confidence.mount},
          {"mount roll, pitch (deg)", fixed(roll / kDeg, 3) + ", " + fixed(pitch / kDeg, 3), r.confidence.mount},
          {"points per channel", std::to_string(m.columns), r.confidence.columns},
          {"range (m)", fixed(m.min_range, 2) + " .. " + fixed(m.max_range, 2), r.confidence.max_range},
          {"dropout", fixed(m.dropout_probability, 4) + " of " + std::to_string(r.dropout_cells) + " cells",
           r.confidence.dropout},
          {"sweep (Hz)", fixed(m.sweep_hz, 2), r.confidence.sweep_hz}};
}

std::string yaml_comment(const data::SensorInference& r, const SensorInferOptions& o) {
  std::ostringstream c;
  c << "Inferred by `toda sensor infer` from " << r.scans << " scans (" << r.points << " returns) of the "
    << o.format << " dataset " << o.root << (o.split.empty() ? "" : " (split " + o.split + ")") << ".\n";
  c << "Confidences in [0, 1] (docs/sensor_inference.md):\n";
  for (const Row& row : summary_rows(r)) c << "  " << row.quantity << ": " << row.value << ", confidence " << fixed(row.confidence, 2) << "\n";
  if (r.ring)
    c << "Ring channel check: " << r.ring->distinct_rings << " rings, " << fixed(100 * r.ring->agreement, 2)
      << " % of returns on their beam's ring, " << (r.ring->ordered ? "ordered" : "NOT ordered")
      << ", largest ring-vs-beam inclination gap " << fixed(r.ring->max_inclination_error / kDeg, 4) << " deg.\n";
  c << "Not inferred (defaults): range noise, beam divergence, intensity calibration, mount yaw.";
  return c.str();
}

int run_sensor_infer(const SensorInferOptions& o) {
  const data::DatasetLocation location{data::parse_dataset_kind(o.format), o.root, o.split, o.version};
  const auto reader = data::open_dataset_reader(location);
  const auto& ids = reader->frame_ids();
  if (ids.empty()) throw data::DatasetError(o.root + ": the split holds no frames");
  const std::size_t n = std::min<std::size_t>(ids.size(), static_cast<std::size_t>(o.scans));
  std::vector<data::Frame> scans;
  for (std::size_t i = 0; i < n; ++i) scans.push_back(reader->read(ids[i * ids.size() / n]));
  spdlog::info("sensor infer: {} of {} frames read", n, ids.size());
  data::SensorInferenceOptions options;
  options.name = o.name;
  const data::SensorInference r = data::infer_sensor(scans, options);

  data::write_sensor_model(o.out, r.model, yaml_comment(r, o));
  const data::SensorModel back = data::load_sensor_model(o.out);  // what LDM and the generator will read
  if (back.beams() != r.model.beams() || back.columns != r.model.columns)
    throw data::DatasetError(o.out + ": the written sensor does not read back as inferred");
  if (!o.evidence.empty()) write_png(o.evidence, render_sensor_evidence(r));

  const std::vector<Row> rows = summary_rows(r);
  if (o.json) {
    nlohmann::json j{{"out", o.out}, {"scans", r.scans}, {"points", r.points}};
    for (const Row& row : rows) j["estimates"].push_back({{"quantity", row.quantity}, {"value", row.value}, {"confidence", row.confidence}});
    nlohmann::json incl = nlohmann::json::array();
    for (double a : r.model.inclinations) incl.push_back(a / kDeg);
    j["inclinations_deg"] = incl;
    j["columns"] = r.model.columns;
    j["mount_height"] = r.model.mount_height();
    if (r.ring)
      j["ring_check"] = {{"distinct_rings", r.ring->distinct_rings},
                         {"agreement", r.ring->agreement},
                         {"ordered", r.ring->ordered},
                         {"max_inclination_error_deg", r.ring->max_inclination_error / kDeg}};
    std::cout << j.dump(1) << "\n";
  } else {
    std::cout << "| quantity | estimate | confidence |\n|---|---|---|\n";
    for (const Row& row : rows) std::cout << "| " << row.quantity << " | " << row.value << " | " << fixed(row.confidence, 2) << " |\n";
    if (r.ring)
      std::cout << "ring channel: " << r.ring->distinct_rings << " rings, " << fixed(100 * r.ring->agreement, 2)
                << " % agree, " << (r.ring->ordered ? "ordered" : "NOT ordered") << "\n";
    std::cout << "wrote " << o.out << (o.evidence.empty() ? "" : " and " + o.evidence) << "\n";
  }
  return 0;
}

}  // namespace

void add_sensor_commands(CLI::App& app, int& exit_code) {
  auto* sensor = app.add_subcommand("sensor", "Sensor models: infer one from unlabelled scans");
  sensor->require_subcommand(1);
  auto o = std::make_shared<SensorInferOptions>();
  auto* infer = sensor->add_subcommand(
      "infer", "Estimate a LiDAR's beams, mount, columns, range and dropout from its scans; write a sensor YAML");
  infer->add_option("--format", o->format, "Dataset format")->required()->check(CLI::IsMember({"kitti", "nuscenes", "waymo"}));
  infer->add_option("root", o->root, "Dataset root folder (Waymo: folder of .tfrecord or one file)")->required();
  infer->add_option("--split", o->split,
                    "KITTI ImageSets name (default train); nuScenes 'all' or a scene-name file; Waymo subfolder");
  infer->add_option("--version", o->version, "nuScenes table folder (default: the only v1.0-*)");
  infer->add_option("--out", o->out, "The sensor YAML to write")->required();
  infer->add_option("--evidence", o->evidence, "Also draw the evidence (elevation histogram, azimuth steps) as PNG");
  infer->add_option("--name", o->name, "The sensor's name in the YAML");
  infer->add_option("--scans", o->scans, "Frames to read, spread over the split")->check(CLI::Range(1, 1000));
  infer->add_flag("--json", o->json, "Print JSON");
  infer->callback([o, &exit_code] {
    try {
      exit_code = run_sensor_infer(*o);
    } catch (const std::exception& e) {
      spdlog::error("sensor infer: {}", e.what());
      exit_code = 1;
    }
  });
}

}  // namespace toda::client
