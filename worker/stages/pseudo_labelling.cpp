#include "worker/stages/pseudo_labelling.h"

#include <ATen/ops/from_blob.h>
#include <ATen/ops/zeros.h>
#include <c10/core/GradMode.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <utility>

#include "augment/data/dataset.h"
#include "augment/data/file_io.h"
#include "model/adversarial_gradient.h"
#include "model/bf16_autocast.h"
#include "model/box_decoding.h"
#include "model/detection_batch.h"
#include "model/detector_training.h"

namespace toda::stages {
namespace {

using toda::data::Box3D;
using toda::data::Frame;

// Eval mode for the scope, every module's flag restored afterwards.
class ModesRestorer {
 public:
  explicit ModesRestorer(torch::nn::Module& model) {
    for (const auto& m : model.modules(/*include_self=*/true)) modes_.emplace_back(m, m->is_training());
  }
  ~ModesRestorer() {
    for (auto& [m, training] : modes_) m->train(training);
  }
  ModesRestorer(const ModesRestorer&) = delete;
  ModesRestorer& operator=(const ModesRestorer&) = delete;

 private:
  std::vector<std::pair<std::shared_ptr<torch::nn::Module>, bool>> modes_;
};

void check_frames(const std::vector<Frame>& frames, const std::string& what) {
  if (frames.empty()) throw std::invalid_argument(what + ": no frames");
  std::set<std::string> ids;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Frame& f = frames[i];
    if (f.frame_id.empty()) throw std::invalid_argument(what + ": frame " + std::to_string(i) + " has no id");
    if (!ids.insert(f.frame_id).second) {
      throw std::invalid_argument(what + ": frame id '" + f.frame_id + "' appears twice");
    }
    if (f.points.size() == 0) throw std::invalid_argument(what + ": frame '" + f.frame_id + "' has no points");
    if (!f.points.xyzi.allFinite()) {
      throw std::invalid_argument(what + ": frame '" + f.frame_id + "' has non-finite points");
    }
  }
}

template <typename F>
void for_chunks(std::size_t n, int chunk, F&& f) {
  for (std::size_t begin = 0; begin < n; begin += static_cast<std::size_t>(chunk)) {
    f(begin, std::min(n, begin + static_cast<std::size_t>(chunk)));
  }
}

std::vector<Frame> slice(const std::vector<Frame>& frames, std::size_t begin, std::size_t end) {
  return std::vector<Frame>(frames.begin() + static_cast<std::ptrdiff_t>(begin),
                            frames.begin() + static_cast<std::ptrdiff_t>(end));
}

// [B, M, 8] target boxes (1-based class, 0 = padding) of the given boxes.
at::Tensor target_tensor(const std::vector<std::vector<Box3D>>& boxes, const std::vector<std::string>& class_names) {
  std::size_t m = 1;
  for (const auto& b : boxes) m = std::max(m, b.size());
  at::Tensor t = at::zeros({static_cast<std::int64_t>(boxes.size()), static_cast<std::int64_t>(m), 8});
  auto a = t.accessor<float, 3>();
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    std::int64_t j = 0;
    for (const Box3D& b : boxes[i]) {
      const auto it = std::find(class_names.begin(), class_names.end(), toda::data::to_string(b.cls));
      if (it == class_names.end()) continue;
      const double v[8] = {b.center.x(), b.center.y(), b.center.z(), b.size.x(), b.size.y(), b.size.z(), b.heading,
                           static_cast<double>(it - class_names.begin() + 1)};
      for (int k = 0; k < 8; ++k) a[static_cast<std::int64_t>(i)][j][k] = static_cast<float>(v[k]);
      ++j;
    }
  }
  return t;
}

}  // namespace

void validate_pseudo_labelling_options(const PseudoLabellingOptions& o) {
  const auto& f = o.filter;
  auto bad = [](const std::string& what) { throw std::invalid_argument("pseudo-labelling: " + what); };
  if (!(f.detection_threshold >= 0 && f.detection_threshold < 1)) bad("detection_threshold must be in [0, 1)");
  if (!(f.keep_threshold >= 0 && f.keep_threshold <= 1)) bad("keep_threshold must be in [0, 1]");
  if (!(f.nms_iou > 0 && f.nms_iou <= 1)) bad("nms_iou must be in (0, 1]");
  if (f.max_boxes < 1) bad("max_boxes must be at least 1");
  if (o.predict_batch_size < 1) bad("predict_batch_size must be at least 1");
  if (o.gradient_batch_size < 1) bad("gradient_batch_size must be at least 1");
}

std::vector<std::vector<Box3D>> teacher_pseudo_boxes(toda::model::CenterPointImpl& teacher,
                                                     const std::vector<Frame>& frames,
                                                     const PseudoLabellingOptions& options) {
  validate_pseudo_labelling_options(options);
  check_frames(frames, "pseudo-labelling");
  toda::model::PostProcessConfig post = teacher.config().post_process;
  post.score_threshold = options.filter.detection_threshold;
  post.nms_iou_threshold = options.filter.nms_iou;
  post.max_post_nms = options.filter.max_boxes;
  const std::vector<std::string> names = teacher.config().class_names();

  std::vector<std::vector<Box3D>> out;
  out.reserve(frames.size());
  const ModesRestorer restore(teacher);
  teacher.eval();
  const c10::NoGradGuard no_grad;
  const toda::model::Bf16CastCacheScope cast_weights_once(options.bf16_autocast, teacher.device());
  for_chunks(frames.size(), options.predict_batch_size, [&](std::size_t begin, std::size_t end) {
    const auto batch =
        toda::model::to_device(toda::model::make_detection_batch(slice(frames, begin, end), names), teacher.device());
    const toda::model::HeadOutput head = toda::model::forward_head(teacher, batch, options.bf16_autocast);
    const auto detections =
        toda::model::decode_detections(head, teacher.classes_per_task(), teacher.head_grid(), post);
    for (auto& boxes : toda::model::to_boxes(detections, names)) {
      out.push_back(toda::augment::filter_pseudo_labels(boxes, options.filter));
    }
  });
  return out;
}

std::vector<toda::augment::PointGradient> pseudo_label_gradients(toda::model::CenterPointImpl& teacher,
                                                                 const std::vector<Frame>& frames,
                                                                 const std::vector<std::vector<Box3D>>& boxes,
                                                                 const PseudoLabellingOptions& options) {
  validate_pseudo_labelling_options(options);
  check_frames(frames, "pseudo-label gradients");
  if (boxes.size() != frames.size()) {
    throw std::invalid_argument("pseudo-label gradients: " + std::to_string(boxes.size()) + " box lists for " +
                                std::to_string(frames.size()) + " frames");
  }
  const std::vector<std::string> names = teacher.config().class_names();
  std::vector<toda::augment::PointGradient> out;
  out.reserve(frames.size());
  for_chunks(frames.size(), options.gradient_batch_size, [&](std::size_t begin, std::size_t end) {
    // The scans' own boxes never enter: the batch is built from the points
    // and the loss targets are the pseudo-boxes alone.
    std::vector<Frame> chunk;
    chunk.reserve(end - begin);
    for (std::size_t i = begin; i < end; ++i) {
      Frame f = toda::data::frame_header(frames[i]);
      f.points = frames[i].points;
      chunk.push_back(std::move(f));
    }
    const auto batch = toda::model::to_device(toda::model::make_detection_batch(chunk, names), teacher.device());
    const std::vector<std::vector<Box3D>> chunk_boxes(boxes.begin() + static_cast<std::ptrdiff_t>(begin),
                                                      boxes.begin() + static_cast<std::ptrdiff_t>(end));
    const at::Tensor targets = target_tensor(chunk_boxes, names).to(teacher.device());
    const toda::model::AdversarialGradient g = toda::model::adversarial_gradient(teacher, batch, targets);
    const at::Tensor xyz = g.xyz.to(at::kCPU, at::kFloat).contiguous();
    std::int64_t total = 0;
    for (const Frame& f : chunk) total += f.points.size();
    if (xyz.size(0) != total) {
      throw std::logic_error("pseudo-label gradients: " + std::to_string(xyz.size(0)) + " gradient rows for " +
                             std::to_string(total) + " points");
    }
    const float* data = xyz.data_ptr<float>();
    std::int64_t row = 0;
    for (const Frame& f : chunk) {
      const std::int64_t n = f.points.size();
      out.emplace_back(Eigen::Map<const toda::augment::PointGradient>(data + row * 3, n, 3));
      row += n;
    }
  });
  return out;
}

std::vector<toda::augment::PseudoLabelRecord> pseudo_label_frames(toda::model::CenterPointImpl& teacher,
                                                                  const std::vector<Frame>& frames,
                                                                  const PseudoLabellingOptions& options) {
  const auto boxes = teacher_pseudo_boxes(teacher, frames, options);
  auto gradients = pseudo_label_gradients(teacher, frames, boxes, options);
  std::vector<toda::augment::PseudoLabelRecord> out(frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    out[i].frame_id = frames[i].frame_id;
    out[i].points_fingerprint = toda::augment::points_fingerprint(frames[i].points);
    out[i].boxes = boxes[i];
    out[i].gradient = std::move(gradients[i]);
  }
  return out;
}

PseudoLabelSummary write_pseudo_label_artifact(toda::model::CenterPointImpl& teacher,
                                               const std::vector<Frame>& frames, const std::string& artifact_path,
                                               const std::string& experiment, const std::string& teacher_checkpoint,
                                               const PseudoLabellingOptions& options,
                                               const std::function<void(std::size_t, std::size_t)>& progress) {
  validate_pseudo_labelling_options(options);
  check_frames(frames, "pseudo-labelling");
  const auto start = std::chrono::steady_clock::now();
  nlohmann::ordered_json header = {
      {"experiment", experiment},
      {"teacher", teacher_checkpoint},
      {"teacher_config", teacher.config().name},
      {"created_by", "toda pseudo-labelling pass"},
      {"options",
       {{"detection_threshold", options.filter.detection_threshold},
        {"nms_iou", options.filter.nms_iou},
        {"max_boxes", options.filter.max_boxes},
        {"keep_threshold", options.filter.keep_threshold},
        {"gradient", "d(L_det)/d(xyz) against the kept pseudo-boxes"},
        {"gradient_batch_size", options.gradient_batch_size}}},
  };
  toda::augment::PseudoLabelArtifactWriter writer(artifact_path, header.dump());
  PseudoLabelSummary summary;
  double score_sum = 0, grad_norm_sum = 0;
  std::int64_t points = 0;
  const int chunk = std::max(16, options.predict_batch_size);
  const auto seconds_since = [](std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  };
  for_chunks(frames.size(), chunk, [&](std::size_t begin, std::size_t end) {
    const std::vector<Frame> part = slice(frames, begin, end);
    // pseudo_label_frames' steps, each timed (both end on the host).
    auto t = std::chrono::steady_clock::now();
    const auto boxes = teacher_pseudo_boxes(teacher, part, options);
    summary.predict_seconds += seconds_since(t);
    t = std::chrono::steady_clock::now();
    const auto gradients = pseudo_label_gradients(teacher, part, boxes, options);
    summary.gradient_seconds += seconds_since(t);
    t = std::chrono::steady_clock::now();
    for (std::size_t i = 0; i < part.size(); ++i) {
      writer.add(part[i].frame_id, part[i].points, boxes[i], gradients[i]);
      summary.frames += 1;
      summary.boxes += boxes[i].size();
      for (const Box3D& b : boxes[i]) score_sum += b.score;
      grad_norm_sum += gradients[i].rowwise().norm().cast<double>().sum();
      points += gradients[i].rows();
    }
    summary.write_seconds += seconds_since(t);
    if (progress) progress(end, frames.size());
  });
  auto finish_started = std::chrono::steady_clock::now();
  writer.finish();
  summary.write_seconds += seconds_since(finish_started);
  summary.mean_score = summary.boxes > 0 ? score_sum / static_cast<double>(summary.boxes) : 0.0;
  summary.mean_gradient_norm = points > 0 ? grad_norm_sum / static_cast<double>(points) : 0.0;
  summary.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  {
    toda::data::write_file_atomically(pseudo_label_summary_path(artifact_path),
                                      nlohmann::ordered_json{{"frames", summary.frames},
                                                             {"boxes", summary.boxes},
                                                             {"mean_score", summary.mean_score},
                                                             {"mean_gradient_norm", summary.mean_gradient_norm},
                                                             {"wall_seconds", summary.wall_seconds},
                                                             {"predict_seconds", summary.predict_seconds},
                                                             {"gradient_seconds", summary.gradient_seconds},
                                                             {"write_seconds", summary.write_seconds}}
                                              .dump(2) +
                                          "\n");
  }
  spdlog::info("pseudo-labelling: {} frames, {} pseudo-boxes (mean score {:.3f}), {:.1f} s -> {}", summary.frames,
               summary.boxes, summary.mean_score, summary.wall_seconds, artifact_path);
  if (summary.frames > 0 && summary.boxes == 0) {
    // Stage 2 still runs, but against empty pseudo-labels it learns that the
    // unlabelled target holds no objects: say so where the user looks.
    spdlog::warn("pseudo-labelling: the teacher kept no pseudo-box in {} frames (none scored >= {:g}); stage 2 "
                 "will train the student on background only. The teacher is likely undertrained: give stage 1 "
                 "more steps or lower pseudo_labels.keep_threshold",
                 summary.frames, options.filter.keep_threshold);
  }
  return summary;
}

std::string pseudo_label_summary_path(const std::string& artifact_path) { return artifact_path + ".summary.json"; }

std::optional<PseudoLabelSummary> read_pseudo_label_summary(const std::string& artifact_path) {
  const std::string path = pseudo_label_summary_path(artifact_path);
  std::ifstream in(path);
  if (!in) return std::nullopt;
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  try {
    if (!j.is_object()) throw toda::data::DatasetError(path + ": not a JSON object");
    PseudoLabelSummary s;
    s.frames = j.at("frames").get<std::size_t>();
    s.boxes = j.at("boxes").get<std::size_t>();
    s.mean_score = j.at("mean_score").get<double>();
    s.mean_gradient_norm = j.at("mean_gradient_norm").get<double>();
    s.wall_seconds = j.at("wall_seconds").get<double>();
    s.predict_seconds = j.value("predict_seconds", 0.0);
    s.gradient_seconds = j.value("gradient_seconds", 0.0);
    s.write_seconds = j.value("write_seconds", 0.0);
    return s;
  } catch (const nlohmann::json::exception& e) {
    throw toda::data::DatasetError(path + ": malformed pseudo-label summary: " + e.what());
  }
}

}  // namespace toda::stages
