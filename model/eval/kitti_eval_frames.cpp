#include "model/eval/kitti_eval_frames.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <system_error>

#include "augment/data/dataset.h"

namespace toda::eval::kitti {

namespace {

namespace fs = std::filesystem;
using data::DatasetError;

// <stem> -> path of every regular *.txt file in `dir`.
std::map<std::string, std::string> text_files(const std::string& dir, const char* role) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw DatasetError(dir + ": not a folder (" + role + ")");
  std::map<std::string, std::string> out;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const fs::path& p = it->path();
    if (p.extension() != ".txt" || !it->is_regular_file(ec)) continue;
    out.emplace(p.stem().string(), p.string());
  }
  if (ec) throw DatasetError(dir + ": cannot list the folder: " + ec.message());
  return out;
}

}  // namespace

std::vector<EvalFrame> read_eval_frames(const std::string& ground_truth_dir, const std::string& detection_dir) {
  const auto gt_files = text_files(ground_truth_dir, "ground-truth labels");
  const auto det_files = text_files(detection_dir, "detections");
  if (gt_files.empty()) throw DatasetError(ground_truth_dir + ": no .txt label files");
  for (const auto& [id, path] : det_files)
    if (!gt_files.count(id)) throw DatasetError(path + ": no ground-truth file " + id + ".txt in " + ground_truth_dir);
  std::vector<EvalFrame> frames;
  frames.reserve(gt_files.size());
  for (const auto& [id, gt_path] : gt_files) {
    const auto det = det_files.find(id);
    if (det == det_files.end())
      throw DatasetError(gt_path + ": no detection file " + id + ".txt in " + detection_dir +
                         " (write an empty file for a frame without detections)");
    EvalFrame f;
    f.id = id;
    f.ground_truth = data::read_kitti_labels(gt_path);
    f.detections = data::read_kitti_labels(det->second);
    for (const data::KittiObject& d : f.detections)
      if (!d.score)
        throw DatasetError(det->second + ":" + std::to_string(d.line) +
                           ": score: missing (a result line has 16 values, the last one the score)");
    frames.push_back(std::move(f));
  }
  return frames;
}

}  // namespace toda::eval::kitti
