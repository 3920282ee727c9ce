#include "worker/stages/training_log.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <utility>
#include <vector>

#include "augment/data/dataset.h"
#include "augment/data/file_io.h"

namespace toda::stages {

namespace {

nlohmann::ordered_json finite_or_null(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}

}  // namespace

TrainingLog::TrainingLog(std::string path, bool append) : path_(std::move(path)) {
  const std::filesystem::path parent = std::filesystem::path(path_).parent_path();
  std::error_code ec;
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  out_.open(path_, append ? std::ios::app : std::ios::trunc);
  if (!out_) throw toda::data::DatasetError("training log " + path_ + ": cannot open for writing");
}

void TrainingLog::write_line(const std::string& line) {
  out_ << line << '\n';
  out_.flush();
  if (!out_) throw toda::data::DatasetError("training log " + path_ + ": write failed");
}

void TrainingLog::write_step(const std::string& stage, std::uint64_t epoch, std::int64_t step, const LossReport& loss,
                             double wall_seconds) {
  nlohmann::ordered_json j;
  j["type"] = "step";
  j["stage"] = stage;
  j["epoch"] = epoch;
  j["step"] = step;
  nlohmann::ordered_json parts;
  parts["total"] = finite_or_null(loss.total);
  for (const LossPart& p : loss.parts) parts[p.name] = finite_or_null(p.value);
  j["loss"] = std::move(parts);
  j["lr"] = finite_or_null(loss.learning_rate);
  j["beta1"] = finite_or_null(loss.beta1);
  j["grad_norm"] = finite_or_null(loss.grad_norm);
  j["samples"] = loss.samples;
  j["wall_s"] = finite_or_null(wall_seconds);
  write_line(j.dump());
}

void TrainingLog::write_evaluation(const std::string& stage, std::uint64_t epochs_done, std::int64_t step,
                                   const DetectionEvaluation& metrics, double wall_seconds) {
  nlohmann::ordered_json j;
  j["type"] = "eval";
  j["stage"] = stage;
  j["epoch"] = epochs_done;
  j["step"] = step;
  j["wall_s"] = finite_or_null(wall_seconds);
  j["metrics"] = metrics.to_json();
  write_line(j.dump());
}

double truncate_training_log(const std::string& path, std::int64_t last_step) {
  std::ifstream in(path);
  if (!in) return 0;
  std::vector<std::string> kept;
  double wall = 0;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;
    nlohmann::json j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (!j.is_object() || !j.contains("step") || !j["step"].is_number_integer())
      throw toda::data::DatasetError("training log " + path + ":" + std::to_string(line_no) +
                                     ": not a JSON object with an integer \"step\"");
    if (j["step"].get<std::int64_t>() > last_step) continue;
    if (j.contains("wall_s") && j["wall_s"].is_number()) wall = std::max(wall, j["wall_s"].get<double>());
    kept.push_back(line);
  }
  in.close();
  std::string text;
  for (const std::string& l : kept) text += l + '\n';
  toda::data::write_file_atomically(path, text);
  return wall;
}

}  // namespace toda::stages
