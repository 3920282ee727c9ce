#include "worker/stages/advmix_sampler.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "augment/data/dataset.h"
#include "experiment_test_support.h"
#include "worker/stages/pseudo_labelling.h"

namespace toda::stages {
namespace {

using toda::data::Frame;
using namespace toda::stages::testing;

toda::augment::PipelineConfig pipeline(const std::string& name) {
  return toda::augment::load_pipeline_config(source_path("configs/augment/" + name + ".yaml"));
}

class AdvMixSamplerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto u = std::make_shared<std::vector<Frame>>();
    for (int i = 0; i < 4; ++i) u->push_back(tiny_street(40 + i, "u" + std::to_string(i)));
    auto l = std::make_shared<std::vector<Frame>>();
    for (int i = 0; i < 3; ++i) l->push_back(tiny_street(60 + i, "l" + std::to_string(i)));
    unlabelled = u;
    labelled = l;
    auto teacher = tiny_model(0.5);
    path = dir.path + "/pl.todapl";
    write_pseudo_label_artifact(*teacher, *unlabelled, path, "test", "none");
    artifact = std::make_shared<toda::augment::PseudoLabelArtifactReader>(path);
  }

  AdvMixSampler make(AdvMixSamplerOptions o) const {
    return AdvMixSampler(pipeline("stage2_advmix"), pipeline("stage2_pointmix"), unlabelled, labelled, artifact, o);
  }

  ScratchFolder dir{"advmix_sampler"};
  std::string path;
  FrameList unlabelled, labelled;
  std::shared_ptr<const toda::augment::PseudoLabelArtifactReader> artifact;
};

// The view's boxes mapped back through its pose.
std::vector<Eigen::Vector3d> centres_in_scan(const Frame& view) {
  std::vector<Eigen::Vector3d> out;
  for (const auto& b : view.boxes) out.push_back((view.pose.matrix() * b.center.homogeneous()).head<3>());
  return out;
}

TEST_F(AdvMixSamplerTest, ViewsShareTheScanAndMapBackToIt) {
  AdvMixSamplerOptions o;
  o.seed = 3;
  o.mixup = false;
  o.labelled_probability = 0;
  const AdvMixSampler sampler = make(o);
  ASSERT_EQ(sampler.size(), 4u);
  for (std::uint64_t i = 0; i < sampler.size(); ++i) {
    const SampleViews v = sampler.sample_views(1, i);
    ASSERT_TRUE(v.second_view);
    const auto record = artifact->read((*unlabelled)[i].frame_id);
    // Both views carry the pseudo-boxes (adversarial keeps them); mapped
    // through their poses they are the pseudo-boxes of the scan again.
    for (const Frame* view : {&v.view, &*v.second_view}) {
      const auto centres = centres_in_scan(*view);
      ASSERT_EQ(centres.size(), record.boxes.size()) << i;
      for (std::size_t j = 0; j < centres.size(); ++j) {
        double best = 1e9;
        for (const auto& b : record.boxes) best = std::min(best, (b.center - centres[j]).norm());
        EXPECT_LT(best, 1e-4) << "view box " << j << " of index " << i;
      }
    }
    EXPECT_TRUE(v.view.pose.matrix().isApprox(v.second_view->pose.matrix(), 1e-12));  // shared augmentation
  }
}

TEST_F(AdvMixSamplerTest, WithoutAdversarialAndMixupTheViewsAreEqual) {
  AdvMixSamplerOptions o;
  o.adversarial = false;
  o.mixup = false;
  const AdvMixSampler sampler = make(o);
  for (std::uint64_t i = 0; i < sampler.size(); ++i) {
    const SampleViews v = sampler.sample_views(0, i);
    EXPECT_TRUE(v.view.points.xyzi == v.second_view->points.xyzi);
  }
  o.adversarial = true;
  o.labelled_probability = 0;
  const AdvMixSampler adversarial = make(o);
  int differ = 0;
  for (std::uint64_t i = 0; i < adversarial.size(); ++i) {
    const SampleViews v = adversarial.sample_views(0, i);
    differ += !(v.view.points.xyzi.rows() == v.second_view->points.xyzi.rows() &&
                v.view.points.xyzi == v.second_view->points.xyzi);
  }
  EXPECT_GT(differ, 0);  // the adversarial op moved, added or removed points
}

TEST_F(AdvMixSamplerTest, DeterministicAndMixRate) {
  AdvMixSamplerOptions o;
  o.seed = 11;
  const AdvMixSampler a = make(o);
  const AdvMixSampler b = make(o);
  for (std::uint64_t i = 0; i < a.size(); ++i) {
    const SampleViews va = a.sample_views(2, i), vb = b.sample_views(2, i);
    EXPECT_TRUE(va.view.points.xyzi == vb.view.points.xyzi);
    EXPECT_TRUE(va.second_view->points.xyzi == vb.second_view->points.xyzi);
  }
  // P_am = 0.6 from the YAML; labelled primaries only where MixUp does not apply.
  std::int64_t mixed = 0, labelled_primary = 0, n = 0;
  for (std::uint64_t e = 0; e < 2000; ++e) {
    for (std::uint64_t i = 0; i < a.size(); ++i, ++n) {
      const bool m = a.mixes(e, i);
      mixed += m;
      const bool l = a.primary_is_labelled(e, i);
      labelled_primary += l;
      EXPECT_FALSE(m && l);
      EXPECT_LT(a.partner_index(e, i), 3u);
    }
  }
  const double p = 0.6, q = 0.4 * 0.3;
  EXPECT_NEAR(double(mixed) / double(n), p, 4.5 * std::sqrt(p * (1 - p) / double(n)));
  EXPECT_NEAR(double(labelled_primary) / double(n), q, 4.5 * std::sqrt(q * (1 - q) / double(n)));
}

TEST_F(AdvMixSamplerTest, RejectsBadInput) {
  AdvMixSamplerOptions o;
  auto missing = std::make_shared<std::vector<Frame>>(*unlabelled);
  missing->push_back(tiny_street(99, "not_labelled"));
  EXPECT_THROW(AdvMixSampler(pipeline("stage2_advmix"), pipeline("stage2_pointmix"), missing, labelled, artifact, o),
               std::invalid_argument);
  EXPECT_THROW(AdvMixSampler(pipeline("stage2_pointmix"), pipeline("stage2_advmix"), unlabelled, labelled, artifact, o),
               std::invalid_argument);  // the clean view holds the adversarial op
  EXPECT_THROW(AdvMixSampler(pipeline("stage2_advmix"), pipeline("stage2_pointmix"), unlabelled,
                             std::make_shared<std::vector<Frame>>(), artifact, o),
               std::invalid_argument);
  o.p_am = 2;
  EXPECT_THROW(make(o), std::invalid_argument);
  o = {};
  const AdvMixSampler s = make(o);
  EXPECT_THROW(s.sample_views(0, 4), std::out_of_range);
  // A scan that changed since the teacher saw it is refused.
  auto changed = std::make_shared<std::vector<Frame>>(*unlabelled);
  (*changed)[0].points.xyzi(0, 2) += 0.5f;
  o.labelled_probability = 0;
  o.mixup = false;
  const AdvMixSampler stale(pipeline("stage2_advmix"), pipeline("stage2_pointmix"), changed, labelled, artifact, o);
  EXPECT_THROW(stale.sample_views(0, 0), toda::data::DatasetError);
}

}  // namespace
}  // namespace toda::stages
