#include "worker/stages/pseudo_label_quality.h"

#include <stdexcept>

#include "augment/data/dataset.h"
#include "augment/data/frame.h"
#include "augment/pseudo_label_artifact.h"
#include "worker/stages/detector_evaluation.h"

namespace toda::stages {

nlohmann::ordered_json PseudoLabelQuality::to_json() const {
  return {{"frames", frames},       {"kept_boxes", kept_boxes}, {"truth_boxes", truth_boxes},
          {"mean_ap", mean_ap},     {"recall_2m", recall},      {"precision_2m", precision}};
}

PseudoLabelQuality measure_pseudo_label_quality(const std::string& artifact_path,
                                                const std::vector<std::string>& frame_ids,
                                                const std::vector<std::vector<toda::data::Box3D>>& truth,
                                                const std::vector<std::string>& class_names) {
  if (frame_ids.size() != truth.size())
    throw std::invalid_argument("pseudo-label quality: " + std::to_string(frame_ids.size()) + " frames but " +
                                std::to_string(truth.size()) + " ground-truth lists");
  if (frame_ids.empty()) throw std::invalid_argument("pseudo-label quality: no frames");
  const toda::augment::PseudoLabelArtifactReader artifact(artifact_path);
  // Frames without points: the metric reads ids and boxes only (the boxes'
  // num_points drops empty ground truth).
  std::vector<toda::data::Frame> frames(frame_ids.size());
  std::vector<std::vector<toda::data::Box3D>> predictions(frame_ids.size());
  for (std::size_t i = 0; i < frame_ids.size(); ++i) {
    if (!artifact.contains(frame_ids[i]))
      throw toda::data::DatasetError(artifact_path + ": no pseudo-labels for frame '" + frame_ids[i] + "'");
    frames[i].frame_id = frame_ids[i];
    frames[i].boxes = truth[i];
    predictions[i] = artifact.read(frame_ids[i]).boxes;
  }
  const DetectionEvaluation e = evaluate_predictions(frames, predictions, class_names);
  PseudoLabelQuality q;
  q.frames = frames.size();
  q.mean_ap = e.mean_ap;
  for (const ClassEvaluation& c : e.classes) {
    q.kept_boxes += c.num_predictions;
    q.truth_boxes += c.num_ground_truth;
    q.recall += c.max_recall / static_cast<double>(e.classes.size());
    q.precision += c.precision_at_max_recall / static_cast<double>(e.classes.size());
  }
  return q;
}

}  // namespace toda::stages
