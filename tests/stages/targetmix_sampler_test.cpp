#include "worker/stages/targetmix_sampler.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <stdexcept>
#include <string>

#include "../augment/mix_test_scenes.h"

namespace toda::stages {
namespace {

using toda::augment::testing::street_frame;
using toda::data::Frame;

constexpr float kSourceTag = 0.25f;
constexpr float kTargetTag = 0.75f;

// A pipeline whose outputs keep the input intensities, so that a sample's
// points tell which scans it came from.
toda::augment::PipelineConfig tagged_pipeline(double p_tm) {
  const std::string text =
      "ops:\n"
      "  - op: random_flip\n"
      "    apply_to: [primary, partner]\n"
      "  - op: random_rotation\n"
      "    apply_to: [primary, partner]\n"
      "  - op: target_mix\n"
      "    with: partner\n"
      "    p_tm: " + std::to_string(p_tm) + "\n"
      "  - op: shuffle\n";
  return toda::augment::parse_pipeline_config_text(text, "<tagged>", ".");
}

FrameList frames(int n, std::uint64_t seed, float tag, const std::string& prefix) {
  auto list = std::make_shared<std::vector<Frame>>();
  for (int i = 0; i < n; ++i) {
    list->push_back(street_frame(seed + static_cast<std::uint64_t>(i), 800, 6, 30, tag, prefix + std::to_string(i)));
  }
  return list;
}

std::set<float> intensities(const Frame& f) {
  std::set<float> out;
  for (Eigen::Index i = 0; i < f.points.xyzi.rows(); ++i) out.insert(f.points.xyzi(i, 3));
  return out;
}

bool same_points(const Frame& a, const Frame& b) {
  return a.points.xyzi.rows() == b.points.xyzi.rows() && a.points.xyzi == b.points.xyzi &&
         a.boxes.size() == b.boxes.size();
}

TEST(TargetMixSampler, SampleCountsPerVariant) {
  const auto src = frames(5, 1, kSourceTag, "s");
  const auto tgt = frames(2, 100, kTargetTag, "t");
  auto make = [&](Stage1Variant v) {
    TargetMixSamplerOptions o;
    o.variant = v;
    return TargetMixSampler(tagged_pipeline(0.2), src, tgt, o);
  };
  EXPECT_EQ(make(Stage1Variant::kSourceOnly).size(), 5u);
  EXPECT_EQ(make(Stage1Variant::kTargetOnly).size(), 2u);
  EXPECT_EQ(make(Stage1Variant::kCoTraining).size(), 7u);
  EXPECT_EQ(make(Stage1Variant::kMix).size(), 7u);  // N_s + N_tl, as the reference
}

TEST(TargetMixSampler, MixRateIsWithinBinomialBound) {
  const auto src = frames(30, 1, kSourceTag, "s");
  const auto tgt = frames(10, 100, kTargetTag, "t");
  for (double p : {0.2, 0.5}) {
    TargetMixSamplerOptions o;
    o.seed = 17;
    TargetMixSampler sampler(tagged_pipeline(p), src, tgt, o);
    ASSERT_DOUBLE_EQ(sampler.mix_probability(), p);
    std::int64_t mixed = 0, unmixed_target = 0, n = 0;
    for (std::uint64_t epoch = 0; epoch < 500; ++epoch) {
      for (std::uint64_t i = 0; i < sampler.size(); ++i, ++n) {
        const Stage1SampleKind k = sampler.kind(epoch, i);
        mixed += k == Stage1SampleKind::kMixed;
        if (k == Stage1SampleKind::kTarget) {
          ++unmixed_target;
          EXPECT_GE(i, 30u);  // unmixed samples follow the index: target only past N_s
        }
      }
    }
    const double rate = static_cast<double>(mixed) / static_cast<double>(n);
    const double sigma = std::sqrt(p * (1 - p) / static_cast<double>(n));
    EXPECT_NEAR(rate, p, 4.5 * sigma) << "p=" << p << " n=" << n;
    // Unmixed target samples: (1 - p) of the N_tl / (N_s + N_tl) = 1/4 share.
    const double target_rate = static_cast<double>(unmixed_target) / static_cast<double>(n);
    const double q = (1 - p) * 0.25;
    EXPECT_NEAR(target_rate, q, 4.5 * std::sqrt(q * (1 - q) / static_cast<double>(n)));
  }
}

TEST(TargetMixSampler, OverrideProbabilityAndExtremes) {
  const auto src = frames(3, 1, kSourceTag, "s");
  const auto tgt = frames(2, 100, kTargetTag, "t");
  TargetMixSamplerOptions o;
  o.p_mix = 1.0;
  TargetMixSampler always(tagged_pipeline(0.2), src, tgt, o);
  o.p_mix = 0.0;
  TargetMixSampler never(tagged_pipeline(0.2), src, tgt, o);
  for (std::uint64_t i = 0; i < always.size(); ++i) {
    EXPECT_EQ(always.kind(3, i), Stage1SampleKind::kMixed);
    EXPECT_NE(never.kind(3, i), Stage1SampleKind::kMixed);
  }
}

TEST(TargetMixSampler, SamplesComeFromTheRightScans) {
  const auto src = frames(3, 1, kSourceTag, "s");
  const auto tgt = frames(2, 100, kTargetTag, "t");
  TargetMixSamplerOptions o;
  o.seed = 5;
  TargetMixSampler sampler(tagged_pipeline(0.5), src, tgt, o);
  int seen_mixed = 0, seen_source = 0, seen_target = 0;
  for (std::uint64_t epoch = 0; epoch < 6; ++epoch) {
    for (std::uint64_t i = 0; i < sampler.size(); ++i) {
      const Frame f = sampler.sample(epoch, i);
      ASSERT_GT(f.points.size(), 0);
      const std::set<float> tags = intensities(f);
      switch (sampler.kind(epoch, i)) {
        case Stage1SampleKind::kMixed:
          ++seen_mixed;
          EXPECT_EQ(tags, (std::set<float>{kSourceTag, kTargetTag}));
          break;
        case Stage1SampleKind::kSource:
          ++seen_source;
          EXPECT_EQ(tags, std::set<float>{kSourceTag});
          EXPECT_EQ(f.points.size(), (*src)[i % 3].points.size());  // the whole scan, flipped and rotated
          break;
        case Stage1SampleKind::kTarget:
          ++seen_target;
          EXPECT_EQ(tags, std::set<float>{kTargetTag});
          EXPECT_EQ(f.points.size(), (*tgt)[(i - 3) % 2].points.size());
          break;
      }
    }
  }
  EXPECT_GT(seen_mixed, 0);
  EXPECT_GT(seen_source, 0);
  EXPECT_GT(seen_target, 0);
}

TEST(TargetMixSampler, CoTrainingNeverMixesAndFollowsTheIndex) {
  const auto src = frames(3, 1, kSourceTag, "s");
  const auto tgt = frames(2, 100, kTargetTag, "t");
  TargetMixSamplerOptions o;
  o.variant = Stage1Variant::kCoTraining;
  TargetMixSampler sampler(tagged_pipeline(0.9), src, tgt, o);
  for (std::uint64_t i = 0; i < sampler.size(); ++i) {
    const std::set<float> tags = intensities(sampler.sample(0, i));
    EXPECT_EQ(tags, std::set<float>{i < 3 ? kSourceTag : kTargetTag}) << i;
  }
}

TEST(TargetMixSampler, DeterministicPerSeedEpochIndex) {
  const auto src = frames(3, 1, kSourceTag, "s");
  const auto tgt = frames(2, 100, kTargetTag, "t");
  TargetMixSamplerOptions o;
  o.seed = 9;
  o.p_mix = 0.5;
  const TargetMixSampler a(tagged_pipeline(0.2), src, tgt, o);
  const TargetMixSampler b(tagged_pipeline(0.2), src, tgt, o);
  o.seed = 10;
  const TargetMixSampler other_seed(tagged_pipeline(0.2), src, tgt, o);
  int differs = 0;
  for (std::uint64_t i = 0; i < a.size(); ++i) {
    const Frame fa = a.sample(2, i);
    EXPECT_TRUE(same_points(fa, b.sample(2, i))) << i;
    EXPECT_TRUE(same_points(fa, a.sample(2, i))) << i;  // repeated calls, any order
    differs += !same_points(fa, a.sample(3, i));
    differs += !same_points(fa, other_seed.sample(2, i));
  }
  EXPECT_GT(differs, 8);
}

TEST(TargetMixSampler, SwitchesEditThePipeline) {
  const std::string path = std::string(TODA_SOURCE_DIR) + "/configs/augment/stage1_targetmix.yaml";
  const auto config = toda::augment::load_pipeline_config(path);
  Stage1PipelineSwitches s;
  s.ldm = false;
  s.enhanced = false;
  s.polar_mix = true;
  const auto edited = apply_stage1_switches(config, s);
  EXPECT_EQ(edited.ops.size() + 1, config.ops.size());
  for (const auto& op : edited.ops) {
    EXPECT_NE(op.type, toda::augment::OpType::kLdm);
    if (op.type == toda::augment::OpType::kTargetMix) {
      const auto& p = std::get<toda::augment::TargetMixParams>(op.params);
      EXPECT_FALSE(p.enhanced);
      EXPECT_TRUE(p.polar_mix);
    }
  }
  const auto cutmix =
      toda::augment::load_pipeline_config(std::string(TODA_SOURCE_DIR) + "/configs/augment/stage1_point_cutmix.yaml");
  Stage1PipelineSwitches enhanced_only;
  enhanced_only.enhanced = true;
  EXPECT_THROW(apply_stage1_switches(cutmix, enhanced_only), std::invalid_argument);
  Stage1PipelineSwitches ldm_on;
  ldm_on.ldm = true;
  EXPECT_THROW(apply_stage1_switches(cutmix, ldm_on), std::invalid_argument);
}

TEST(TargetMixSampler, RejectsBadInput) {
  const auto src = frames(3, 1, kSourceTag, "s");
  const auto tgt = frames(2, 100, kTargetTag, "t");
  const auto empty = std::make_shared<std::vector<Frame>>();
  TargetMixSamplerOptions o;
  EXPECT_THROW(TargetMixSampler(tagged_pipeline(0.2), src, empty, o), std::invalid_argument);
  EXPECT_THROW(TargetMixSampler(tagged_pipeline(0.2), nullptr, tgt, o), std::invalid_argument);
  o.p_mix = 1.5;
  EXPECT_THROW(TargetMixSampler(tagged_pipeline(0.2), src, tgt, o), std::invalid_argument);
  o.p_mix = 0.3;
  o.variant = Stage1Variant::kSourceOnly;  // p_mix with a variant that never mixes
  EXPECT_THROW(TargetMixSampler(tagged_pipeline(0.2), src, tgt, o), std::invalid_argument);
  o = {};
  const auto plain = toda::augment::parse_pipeline_config_text("ops:\n  - op: shuffle\n", "<plain>", ".");
  try {
    TargetMixSampler(plain, src, tgt, o);
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("target_mix or point_cutmix"), std::string::npos) << e.what();
  }
  o.variant = Stage1Variant::kTargetOnly;
  TargetMixSampler target_only(plain, nullptr, tgt, o);  // needs no source
  EXPECT_EQ(target_only.size(), 2u);
  EXPECT_THROW(target_only.sample(0, 2), std::out_of_range);
  EXPECT_THROW(parse_stage1_variant("cutmix"), std::invalid_argument);
  EXPECT_EQ(parse_stage1_variant("co_training"), Stage1Variant::kCoTraining);
}

}  // namespace
}  // namespace toda::stages
