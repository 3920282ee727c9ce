#include "worker/stages/pseudo_labelling.h"

#include <ATen/ops/allclose.h>
#include <ATen/ops/from_blob.h>
#include <ATen/ops/zeros.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "augment/data/dataset.h"
#include "augment/data/geometry.h"
#include "model/adversarial_gradient.h"
#include "model/detection_batch.h"
#include "experiment_test_support.h"
#include "worker/stages/pseudo_label_quality.h"

namespace toda::stages {
namespace {

using toda::data::Box3D;
using toda::data::Frame;
using namespace toda::stages::testing;

// [1, M, 8] targets of boxes (class 1 = car), written independently of the
// code under test.
at::Tensor targets_of(const std::vector<Box3D>& boxes) {
  const std::int64_t m = std::max<std::int64_t>(1, static_cast<std::int64_t>(boxes.size()));
  at::Tensor t = at::zeros({1, m, 8});
  for (std::size_t j = 0; j < boxes.size(); ++j) {
    const Box3D& b = boxes[j];
    const float row[8] = {float(b.center.x()), float(b.center.y()), float(b.center.z()), float(b.size.x()),
                          float(b.size.y()),   float(b.size.z()),   float(b.heading),    1.f};
    for (int k = 0; k < 8; ++k) t[0][static_cast<std::int64_t>(j)][k] = row[k];
  }
  return t;
}

at::Tensor as_tensor(const toda::augment::PointGradient& g) {
  return at::from_blob(const_cast<float*>(g.data()), {g.rows(), 3}, at::kFloat).clone();
}

class PseudoLabelling : public ::testing::Test {
 protected:
  toda::model::CenterPoint model = tiny_model(/*heatmap_bias=*/0.5);
  std::vector<Frame> frames{tiny_street(11, "a"), tiny_street(12, "b"), tiny_street(13, "c")};
};

TEST_F(PseudoLabelling, GradientComesFromPseudoBoxesNeverFromGroundTruth) {
  const auto records = pseudo_label_frames(*model, frames);
  ASSERT_EQ(records.size(), frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Frame& f = frames[i];
    const auto& r = records[i];
    ASSERT_EQ(r.frame_id, f.frame_id);
    ASSERT_FALSE(r.boxes.empty()) << "the biased teacher should emit pseudo-boxes";
    ASSERT_FALSE(f.boxes.empty());
    ASSERT_EQ(r.gradient.rows(), f.points.size());
    // The planted GT (the frame's own cars) differs from the pseudo-boxes.
    const auto batch = toda::model::make_detection_batch({f}, model->config().class_names());
    const at::Tensor against_pseudo = toda::model::adversarial_gradient(*model, batch, targets_of(r.boxes)).xyz;
    const at::Tensor against_gt = toda::model::adversarial_gradient(*model, batch, batch.gt_boxes).xyz;
    const at::Tensor ours = as_tensor(r.gradient);
    EXPECT_TRUE(at::allclose(ours, against_pseudo, 1e-5, 1e-8)) << "frame " << f.frame_id;
    EXPECT_GT((ours - against_gt).abs().max().item<double>(), 1e-3 * against_gt.abs().max().item<double>());
    EXPECT_GT(ours.abs().sum().item<double>(), 0.0);
    EXPECT_EQ(r.points_fingerprint, toda::augment::points_fingerprint(f.points));
  }
}

// Batching the gradient pass changes its cost, not its gradients: each
// scan keeps its own loss normalisation.
TEST_F(PseudoLabelling, GradientBatchSizeChangesNoGradient) {
  PseudoLabellingOptions one, three;
  one.gradient_batch_size = 1;
  three.gradient_batch_size = 3;
  const auto a = pseudo_label_frames(*model, frames, one);
  const auto b = pseudo_label_frames(*model, frames, three);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const at::Tensor ga = as_tensor(a[i].gradient), gb = as_tensor(b[i].gradient);
    ASSERT_EQ(ga.sizes(), gb.sizes());
    EXPECT_GT(ga.abs().sum().item<double>(), 0.0);
    EXPECT_TRUE(at::allclose(ga, gb, 1e-4, 1e-8)) << "frame " << frames[i].frame_id << ": max difference "
                                                  << (ga - gb).abs().max().item<double>();
  }
}

TEST_F(PseudoLabelling, ScansWithoutBoxesGiveTheSameRecords) {
  // Removing the frames' GT changes nothing: it is never read.
  std::vector<Frame> unlabelled = frames;
  for (auto& f : unlabelled) f.boxes.clear();
  const auto with_gt = pseudo_label_frames(*model, frames);
  const auto without = pseudo_label_frames(*model, unlabelled);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    ASSERT_EQ(with_gt[i].boxes.size(), without[i].boxes.size());
    // Equal up to the CPU's multi-threaded scatter reductions, whose order is
    // not fixed; using the GT instead would move it by far more (previous test).
    const at::Tensor a = as_tensor(with_gt[i].gradient), b = as_tensor(without[i].gradient);
    ASSERT_EQ(a.sizes(), b.sizes());
    EXPECT_TRUE(at::allclose(a, b, 1e-5, 1e-8)) << "frame " << frames[i].frame_id;
  }
}

TEST_F(PseudoLabelling, FilterThresholds) {
  PseudoLabellingOptions o;
  const auto boxes = teacher_pseudo_boxes(*model, frames, o);
  for (const auto& list : boxes) {
    ASSERT_LE(list.size(), 83u);
    for (std::size_t a = 0; a < list.size(); ++a) {
      EXPECT_GE(list[a].score, 0.3f);
      if (a > 0) {
        EXPECT_GE(list[a - 1].score, list[a].score);
      }
      for (std::size_t b = a + 1; b < list.size(); ++b) EXPECT_LE(toda::data::bev_iou(list[a], list[b]), 0.2 + 1e-9);
    }
  }
  // A cap of 5 keeps the first 5 of the greedy NMS order.
  PseudoLabellingOptions five = o;
  five.filter.max_boxes = 5;
  const auto capped = teacher_pseudo_boxes(*model, frames, five);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    ASSERT_EQ(capped[i].size(), std::min<std::size_t>(5, boxes[i].size()));
    for (std::size_t j = 0; j < capped[i].size(); ++j) {
      EXPECT_EQ(capped[i][j].center, boxes[i][j].center);
      EXPECT_EQ(capped[i][j].score, boxes[i][j].score);
    }
  }
  // A higher keep threshold keeps exactly the boxes above it.
  PseudoLabellingOptions strict = o;
  strict.filter.keep_threshold = 0.6;
  const auto kept = teacher_pseudo_boxes(*model, frames, strict);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    std::size_t expected = 0;
    for (const auto& b : boxes[i]) expected += b.score >= 0.6f;
    EXPECT_EQ(kept[i].size(), expected);
  }
  // A teacher that is unsure of everything leaves no pseudo-box.
  auto shy = tiny_model(/*heatmap_bias=*/-8.0);
  for (const auto& list : teacher_pseudo_boxes(*shy, frames, o)) EXPECT_TRUE(list.empty());
}

TEST_F(PseudoLabelling, ArtifactRoundTripAndTeacherUntouched) {
  ScratchFolder dir("pseudo_labelling");
  const std::string path = dir.path + "/pseudo_labels.todapl";
  std::vector<at::Tensor> before;
  for (const auto& p : model->parameters()) before.push_back(p.detach().clone());
  for (const auto& b : model->buffers()) before.push_back(b.detach().clone());
  const bool was_training = model->is_training();

  std::size_t progress_calls = 0;
  const PseudoLabelSummary s = write_pseudo_label_artifact(*model, frames, path, "exp", "teacher.pt", {},
                                                           [&](std::size_t, std::size_t) { ++progress_calls; });
  EXPECT_EQ(s.frames, frames.size());
  EXPECT_GT(s.boxes, 0u);
  EXPECT_GE(s.mean_score, 0.3);
  EXPECT_GT(progress_calls, 0u);
  // The summary beside the artifact says the same.
  const auto saved = read_pseudo_label_summary(path);
  ASSERT_TRUE(saved.has_value());
  EXPECT_EQ(saved->frames, s.frames);
  EXPECT_EQ(saved->boxes, s.boxes);
  EXPECT_DOUBLE_EQ(saved->mean_score, s.mean_score);
  EXPECT_FALSE(read_pseudo_label_summary(dir.path + "/none.todapl").has_value());
  { std::ofstream(pseudo_label_summary_path(dir.path + "/bad.todapl")) << "{\"frames\": 1}"; }
  EXPECT_THROW(read_pseudo_label_summary(dir.path + "/bad.todapl"), toda::data::DatasetError);

  std::size_t k = 0;
  for (const auto& p : model->parameters()) EXPECT_TRUE(p.detach().equal(before[k++]));
  for (const auto& b : model->buffers()) EXPECT_TRUE(b.detach().equal(before[k++]));
  EXPECT_EQ(model->is_training(), was_training);

  const auto expected = pseudo_label_frames(*model, frames);
  toda::augment::PseudoLabelArtifactReader reader(path);
  EXPECT_NE(reader.header_json().find("\"experiment\":\"exp\""), std::string::npos) << reader.header_json();
  EXPECT_EQ(reader.frame_ids().size(), frames.size());
  std::size_t boxes = 0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto r = reader.read_for(frames[i]);
    ASSERT_EQ(r.boxes.size(), expected[i].boxes.size());
    boxes += r.boxes.size();
    for (std::size_t j = 0; j < r.boxes.size(); ++j) {
      EXPECT_NEAR((r.boxes[j].center - expected[i].boxes[j].center).norm(), 0.0, 1e-6);
      EXPECT_FLOAT_EQ(r.boxes[j].score, expected[i].boxes[j].score);
    }
    EXPECT_TRUE(r.gradient == expected[i].gradient);
  }
  EXPECT_EQ(boxes, s.boxes);
  Frame moved = frames[0];
  moved.points.xyzi(0, 0) += 1.f;
  EXPECT_THROW(reader.read_for(moved), toda::data::DatasetError);
}

// The artifact's boxes scored against hidden boxes: themselves score one;
// hidden boxes the teacher missed lower the recall, pseudo-boxes with no
// hidden box the precision.
TEST_F(PseudoLabelling, QualityScoresTheArtifactsBoxesAgainstTheHiddenOnes) {
  ScratchFolder dir("pseudo_label_quality");
  const std::string path = dir.path + "/pseudo_labels.todapl";
  write_pseudo_label_artifact(*model, frames, path, "exp", "teacher.pt");
  toda::augment::PseudoLabelArtifactReader reader(path);
  std::vector<std::string> ids;
  std::vector<std::vector<Box3D>> same;
  std::size_t kept = 0;
  for (const Frame& f : frames) {
    ids.push_back(f.frame_id);
    std::vector<Box3D> boxes = reader.read(f.frame_id).boxes;
    for (Box3D& b : boxes) b.num_points = 10;
    kept += boxes.size();
    same.push_back(boxes);
  }
  ASSERT_GT(kept, 0u);
  const PseudoLabelQuality perfect = measure_pseudo_label_quality(path, ids, same, {"car"});
  EXPECT_EQ(perfect.frames, frames.size());
  EXPECT_EQ(perfect.kept_boxes, kept);
  EXPECT_NEAR(perfect.mean_ap, 1.0, 1e-9);
  EXPECT_NEAR(perfect.recall, 1.0, 1e-9);
  EXPECT_NEAR(perfect.precision, 1.0, 1e-9);
  // Twice the hidden boxes (each copy 20 m away from every box): the
  // pseudo-boxes find half of them, all of theirs correct.
  std::vector<std::vector<Box3D>> doubled = same;
  for (auto& boxes : doubled) {
    const std::size_t n = boxes.size();
    for (std::size_t j = 0; j < n; ++j) {
      Box3D far = boxes[j];
      far.center.y() += far.center.y() > 0 ? -20.0 : 20.0;
      boxes.push_back(far);
    }
  }
  const PseudoLabelQuality half = measure_pseudo_label_quality(path, ids, doubled, {"car"});
  EXPECT_EQ(half.truth_boxes, 2 * perfect.truth_boxes);
  EXPECT_LE(half.recall, 0.5 + 1e-9);
  EXPECT_GT(half.recall, 0.3);
  EXPECT_NEAR(half.precision, 1.0, 1e-9);
  // No hidden boxes: nothing found, nothing correct.
  const PseudoLabelQuality none =
      measure_pseudo_label_quality(path, ids, std::vector<std::vector<Box3D>>(frames.size()), {"car"});
  EXPECT_EQ(none.truth_boxes, 0u);
  EXPECT_NEAR(none.mean_ap, 0.0, 1e-12);
  EXPECT_NEAR(none.precision, 0.0, 1e-12);
  EXPECT_THROW(measure_pseudo_label_quality(path, {"a"}, same, {"car"}), std::invalid_argument);
  EXPECT_THROW(measure_pseudo_label_quality(path, {}, {}, {"car"}), std::invalid_argument);
  std::vector<std::string> unknown = ids;
  unknown[0] = "not-in-the-artifact";
  EXPECT_THROW(measure_pseudo_label_quality(path, unknown, same, {"car"}), toda::data::DatasetError);
  EXPECT_THROW(measure_pseudo_label_quality(dir.path + "/missing.todapl", ids, same, {"car"}),
               toda::data::DatasetError);
}

TEST_F(PseudoLabelling, RejectsBadInput) {
  EXPECT_THROW(pseudo_label_frames(*model, {}), std::invalid_argument);
  std::vector<Frame> twice{frames[0], frames[0]};
  EXPECT_THROW(pseudo_label_frames(*model, twice), std::invalid_argument);
  std::vector<Frame> nan{frames[0]};
  nan[0].points.xyzi(3, 1) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(pseudo_label_frames(*model, nan), std::invalid_argument);
  std::vector<Frame> empty{frames[0]};
  empty[0].points.xyzi.resize(0, 4);
  EXPECT_THROW(pseudo_label_frames(*model, empty), std::invalid_argument);
  PseudoLabellingOptions bad;
  bad.filter.keep_threshold = 1.5;
  EXPECT_THROW(pseudo_label_frames(*model, frames, bad), std::invalid_argument);
  bad = {};
  bad.gradient_batch_size = 0;
  EXPECT_THROW(pseudo_label_frames(*model, frames, bad), std::invalid_argument);
  EXPECT_THROW(pseudo_label_gradients(*model, frames, {{}}), std::invalid_argument);
}

}  // namespace
}  // namespace toda::stages
