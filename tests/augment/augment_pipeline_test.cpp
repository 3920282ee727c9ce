#include "augment/augment_pipeline.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>

#include "augment/data/dataset.h"
#include "augment/data/geometry.h"
#include "augment/pipeline_sample_codec.h"
#include "augment/random_draws.h"
#include "augment/range_crop.h"
#include "mix_test_scenes.h"

namespace toda::augment {
namespace {

using toda::data::Box3D;
using toda::data::DatasetError;
using toda::data::Frame;
using testing::street_frame;

const std::string kConfigDir = std::string(TODA_SOURCE_DIR) + "/configs/augment";

PipelineConfig parse(const std::string& yaml) { return parse_pipeline_config_text(yaml, "test.yaml", kConfigDir); }

AugmentPipeline pipeline_of(const std::string& yaml, const std::vector<Frame>& database = {}) {
  return AugmentPipeline(parse(yaml), database);
}

Frame source_frame(std::uint64_t seed) { return street_frame(seed, 3000, 10, 40, 0.25f, "src"); }
Frame target_frame(std::uint64_t seed) { return street_frame(seed + 1000, 3000, 10, 40, 0.75f, "tgt"); }

SampleInputs inputs_of(std::uint64_t seed) {
  SampleInputs in;
  in.primary = make_sample(source_frame(seed), Origin::kSource);
  in.partner = make_sample(target_frame(seed), Origin::kTarget);
  return in;
}

// The message of the exception of type E that f throws ("" and a failure if none).
template <typename E, typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong exception type: " << e.what();
    return "";
  }
  ADD_FAILURE() << "no exception";
  return "";
}

bool has(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// The invariants every op keeps (see pipeline_ops.h).
void expect_consistent(const Sample& s, const std::string& what) {
  SCOPED_TRACE(what);
  ASSERT_EQ(static_cast<std::int64_t>(s.point_origin.size()), s.frame.points.size());
  ASSERT_EQ(s.box_origin.size(), s.frame.boxes.size());
  EXPECT_NO_THROW(s.frame.points.check_consistent("sample"));
  if (s.gradient) {
    EXPECT_EQ(s.gradient->rows(), s.frame.points.size());
  }
  const auto counts = toda::data::count_points_in_boxes(s.frame.points.xyzi, s.frame.boxes);
  for (std::size_t b = 0; b < s.frame.boxes.size(); ++b) EXPECT_EQ(s.frame.boxes[b].num_points, counts[b]) << "box " << b;
  EXPECT_TRUE(s.frame.points.xyzi.allFinite());
}

// ------------------------------------------------------------------ config

TEST(PipelineConfig, ExampleConfigsLoadRoundTripAndBuild) {
  int files = 0;
  std::vector<Frame> database{target_frame(1), target_frame(2)};
  for (const auto& entry : std::filesystem::directory_iterator(kConfigDir)) {
    if (entry.path().extension() != ".yaml") continue;
    SCOPED_TRACE(entry.path().string());
    ++files;
    const PipelineConfig c1 = load_pipeline_config(entry.path().string());
    const std::string y1 = to_yaml(c1);
    const PipelineConfig c2 = parse_pipeline_config_text(y1, "round trip", c1.base_dir);
    EXPECT_EQ(to_yaml(c2), y1);
    ASSERT_EQ(c2.ops.size(), c1.ops.size());
    for (std::size_t i = 0; i < c1.ops.size(); ++i) {
      EXPECT_EQ(c2.ops[i].type, c1.ops[i].type);
      EXPECT_EQ(c2.ops[i].apply_to, c1.ops[i].apply_to);
      EXPECT_EQ(c2.ops[i].stream, c1.ops[i].stream);
    }
    EXPECT_NO_THROW(AugmentPipeline(c1, database));  // every sensor resolves
  }
  EXPECT_GE(files, 5);
}

TEST(PipelineConfig, Stage1ReadsAsWritten) {
  const PipelineConfig c = load_pipeline_config(kConfigDir + "/stage1_targetmix.yaml");
  ASSERT_EQ(c.ops.size(), 8u);
  EXPECT_EQ(c.ops[0].type, OpType::kLdm);
  const auto& ldm = std::get<LdmParams>(c.ops[0].params);
  EXPECT_EQ(ldm.source, "waymo_top");
  EXPECT_EQ(c.sensor_path(ldm.target),
            std::filesystem::path(std::string(TODA_SOURCE_DIR) + "/configs/sensors/nuscenes_hdl32e.yaml")
                .lexically_normal()
                .string());
  EXPECT_EQ(c.ops[1].apply_to, (std::vector<InputSlot>{InputSlot::kPrimary, InputSlot::kPartner}));
  const auto& rot = std::get<RotationParams>(c.ops[2].params);
  EXPECT_EQ(rot.min_deg, -45);
  EXPECT_EQ(rot.max_deg, 45);
  const auto& tm = std::get<TargetMixParams>(c.ops[5].params);
  EXPECT_EQ(tm.k, 3);
  EXPECT_EQ(tm.width_deg, 90);
  EXPECT_EQ(tm.p_tm, 0.2);
  EXPECT_TRUE(tm.enhanced);
  EXPECT_TRUE(tm.paste);
  EXPECT_FALSE(tm.polar_mix);
  const auto& crop = std::get<RangeCropParams>(c.ops[6].params);
  EXPECT_EQ(crop.range[5], 4.8);
  EXPECT_EQ(c.ops[7].type, OpType::kShuffle);
}

TEST(PipelineConfig, DefaultsAreThePapers) {
  const PipelineConfig c = parse(
      "ops:\n  - op: adversarial\n  - op: target_mix\n  - op: point_mixup\n  - op: random_rotation\n"
      "  - op: gt_sampling\n  - op: range_crop\n");
  const auto& tm = std::get<TargetMixParams>(c.ops[1].params);
  EXPECT_EQ(tm.k, 3);
  EXPECT_EQ(tm.width_deg, 90);
  EXPECT_EQ(tm.unmixed, UnmixedSample::kSource);
  EXPECT_EQ(std::get<PointMixUpParams>(c.ops[2].params).margin, 0.1);
  EXPECT_FALSE(std::get<PointMixUpParams>(c.ops[2].params).lambda);
  const auto& adv = std::get<AdversarialParams>(c.ops[0].params);
  EXPECT_EQ(adv.fraction, 0.5);
  EXPECT_EQ(adv.epsilon, 0.001);
  EXPECT_EQ(adv.score_threshold, 0.3);
  EXPECT_EQ(std::get<RotationParams>(c.ops[3].params).max_deg, 45);
  EXPECT_EQ(std::get<GtSamplingParams>(c.ops[4].params).count, 2);
  EXPECT_EQ(std::get<RangeCropParams>(c.ops[5].params).range[0], -54);
}

// Random valid configs write and read back to the same text.
TEST(PipelineConfig, RandomConfigsRoundTrip) {
  SampleRng rng(99);
  auto u = [&](double a, double b) { return uniform(rng, a, b); };
  auto i = [&](std::int64_t a, std::int64_t b) { return a + uniform_index(rng, b - a + 1); };
  for (int trial = 0; trial < 100; ++trial) {
    PipelineConfig c;
    c.origin = "random";
    c.base_dir = kConfigDir;
    c.description = trial % 2 ? "random: \"quoted\" text" : "";
    const int n = static_cast<int>(i(1, 8));
    for (int k = 0; k < n; ++k) {
      OpConfig op;
      op.type = static_cast<OpType>(i(1, 12));  // everything but ldm (order rules) ...
      if (op.type == OpType::kAdversarial) op.type = OpType::kShuffle;  // ... and adversarial
      if (uniform01(rng) < 0.3) op.stream = static_cast<std::uint64_t>(i(0, 1000));
      if (!op_spec(op.type).two_inputs && uniform01(rng) < 0.5)
        op.apply_to = uniform01(rng) < 0.5 ? std::vector<InputSlot>{InputSlot::kPartner}
                                           : std::vector<InputSlot>{InputSlot::kPartner, InputSlot::kPrimary};
      switch (op.type) {
        case OpType::kIntensityNormalization:
          op.params = IntensityParams{static_cast<TanhChoice>(i(0, 2)), uniform01(rng) < 0.5};
          break;
        case OpType::kRandomFlip: op.params = FlipParams{true, uniform01(rng) < 0.5, u(0, 1)}; break;
        case OpType::kRandomRotation: {
          const double a = u(-180, 180), b = u(-180, 180);
          op.params = RotationParams{std::min(a, b), std::max(a, b)};
          break;
        }
        case OpType::kRandomScaling: op.params = ScalingParams{u(0.5, 1), u(1, 2)}; break;
        case OpType::kRandomTranslation: op.params = TranslationParams{{u(0, 1), u(0, 1), u(0, 0.3)}}; break;
        case OpType::kGtSampling:
          op.params = GtSamplingParams{static_cast<toda::data::ObjectClass>(i(0, 6)), static_cast<int>(i(0, 5)), -1,
                                       static_cast<int>(i(0, 20))};
          break;
        case OpType::kTargetMix:
          op.params = TargetMixParams{static_cast<int>(i(1, 6)), u(1, 360), u(0, 1), uniform01(rng) < 0.5,
                                      uniform01(rng) < 0.5, uniform01(rng) < 0.5, static_cast<int>(i(1, 200)),
                                      static_cast<int>(i(0, 10)), static_cast<UnmixedSample>(i(0, 1))};
          break;
        case OpType::kPointCutMix:
          op.params = PointCutMixParams{u(0, 1), {u(10, 200), u(10, 200)}, u(0.1, 0.5), u(0.5, 1), u(0.1, 1), i(0, 20000),
                                        static_cast<int>(i(1, 300))};
          break;
        case OpType::kPointMixUp: {
          PointMixUpParams p{u(0, 1), u(0, 1), std::nullopt};
          if (uniform01(rng) < 0.5) p.lambda = u(0, 1);
          op.params = p;
          break;
        }
        case OpType::kRangeCrop:
          op.params = RangeCropParams{{u(-80, -1), u(-80, -1), u(-5, -1), u(1, 80), u(1, 80), u(1, 6)}};
          break;
        default: op.params = ShuffleParams{}; break;
      }
      c.ops.push_back(op);
    }
    const std::string y1 = to_yaml(c);
    PipelineConfig c2;
    ASSERT_NO_THROW(c2 = parse_pipeline_config_text(y1, "random", kConfigDir)) << y1;
    ASSERT_EQ(to_yaml(c2), y1);
    EXPECT_EQ(c2.description, c.description);
  }
}

TEST(PipelineConfig, ErrorsNameTheFileTheOpAndTheKey) {
  struct Case {
    std::string yaml;
    std::vector<std::string> parts;
  };
  const std::vector<Case> cases = {
      {"ops:\n  - op: shuffle\n  - op: mixmatch\n", {"test.yaml:3", "ops[1]", "'op'", "unknown op 'mixmatch'"}},
      {"ops:\n  - op: shuffle\n  - op: target_mix\n    pt_m: 0.3\n", {"test.yaml:4", "ops[1] (target_mix)", "'pt_m'", "unknown key"}},
      {"ops:\n  - op: target_mix\n    p_tm: high\n", {"ops[0] (target_mix)", "'p_tm'", "expected a number"}},
      {"ops:\n  - op: target_mix\n    p_tm: 1.5\n", {"ops[0] (target_mix)", "'p_tm'", "outside [0, 1]"}},
      {"ops:\n  - op: point_mixup\n    probability: -0.1\n", {"ops[0] (point_mixup)", "'probability'", "outside"}},
      {"ops:\n  - op: random_flip\n    probability: 2\n", {"ops[0] (random_flip)", "'probability'"}},
      {"ops:\n  - op: target_mix\n    k: 2.5\n", {"'k'", "expected an integer"}},
      {"ops:\n  - op: target_mix\n    enhanced: maybe\n", {"'enhanced'", "true or false"}},
      {"ops:\n  - op: target_mix\n    width_deg: 0\n", {"'width_deg'", "(0, 360]"}},
      {"ops:\n  - op: target_mix\n    unmixed: both\n", {"'unmixed'", "not one of source, target"}},
      {"ops:\n  - op: target_mix\n    with: primary\n", {"'with'", "expected partner"}},
      {"ops:\n  - op: target_mix\n    apply_to: partner\n", {"'apply_to'", "unknown key"}},
      {"ops:\n  - op: shuffle\n    apply_to: [primary, primary]\n", {"'apply_to'", "twice"}},
      {"ops:\n  - op: shuffle\n    apply_to: teacher\n", {"'apply_to'", "unknown input 'teacher'"}},
      {"ops:\n  - op: random_flip\n    axes: [x, z]\n", {"'axes'", "'z'"}},
      {"ops:\n  - op: random_scaling\n    range: [1.1, 0.9]\n", {"'range'", "min <= max"}},
      {"ops:\n  - op: random_scaling\n    range: [0.9]\n", {"'range'", "list of 2 numbers"}},
      {"ops:\n  - op: random_translation\n    std: [0.1, -1, 0]\n", {"'std'", ">= 0"}},
      {"ops:\n  - op: range_crop\n    range: [0, 0, 0, 0, 1, 1]\n", {"'range'", "min < max"}},
      {"ops:\n  - op: gt_sampling\n    class: spaceship\n", {"'class'", "spaceship"}},
      {"ops:\n  - op: gt_sampling\n    count: 3\n    max_candidates: 2\n", {"'max_candidates'"}},
      {"ops:\n  - op: ldm\n    target: vlp16\n", {"ops[0] (ldm)", "'source' is required"}},
      {"ops:\n  - op: ldm\n    source: a\n    target: b\n    mode: nearest\n", {"'mode'", "beam_matching, ratio"}},
      {"ops:\n  - op: adversarial\n    fraction: 0\n", {"'fraction'", "(0, 1]"}},
      {"ops:\n  - op: adversarial\n    fraction_mode: random\n", {"'fraction_mode'"}},
      {"ops:\n  - op: shuffle\n    stream: -1\n", {"'stream'", "outside"}},
      {"ops:\n  - shuffle\n", {"test.yaml:2", "ops[0]", "expected a map"}},
      {"ops: []\n", {"test.yaml", "'ops'", "non-empty list"}},
      {"steps:\n  - op: shuffle\n", {"test.yaml", "'steps'", "unknown key"}},
      {"ops:\n  - op: shuffle\n  - op: [unclosed\n", {"test.yaml", "malformed YAML"}},
      // Order rules.
      {"ops:\n  - op: random_rotation\n  - op: ldm\n    source: waymo_top\n    target: vlp16\n",
       {"test.yaml:3", "ops[1] (ldm) on primary must come before ops[0] (random_rotation)"}},
      {"ops:\n  - op: shuffle\n  - op: adversarial\n", {"ops[1] (adversarial) on primary must come before ops[0] (shuffle)"}},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.yaml);
    const std::string message = error_of<std::invalid_argument>([&] { parse(c.yaml); });
    for (const auto& part : c.parts) EXPECT_TRUE(has(message, part)) << "'" << part << "' not in: " << message;
  }
  // Allowed orders: ldm after crop and shuffle; ldm and adversarial on one input after ops on the other.
  EXPECT_NO_THROW(parse("ops:\n  - op: range_crop\n  - op: shuffle\n  - op: ldm\n    source: waymo_top\n    target: vlp16\n"));
  EXPECT_NO_THROW(parse("ops:\n  - op: random_flip\n    apply_to: partner\n  - op: adversarial\n"));
  EXPECT_NO_THROW(parse("ops:\n  - op: intensity_normalization\n  - op: adversarial\n"));
}

TEST(PipelineConfig, UnreadableFilesAreDatasetErrors) {
  const std::string m = error_of<DatasetError>([] { load_pipeline_config("/nonexistent/pipe.yaml"); });
  EXPECT_TRUE(has(m, "/nonexistent/pipe.yaml"));
  const std::string s = error_of<DatasetError>(
      [] { pipeline_of("ops:\n  - op: ldm\n    source: no_such_lidar\n    target: vlp16\n"); });
  EXPECT_TRUE(has(s, "ops[0] (ldm)")) << s;
  EXPECT_TRUE(has(s, "no_such_lidar.yaml")) << s;
}

// ------------------------------------------------------------------ seeds

TEST(PipelineSeeds, StreamsAreKeyedByTypeOrdinalSlotAndSample) {
  const auto p = pipeline_of(
      "ops:\n  - op: random_flip\n  - op: shuffle\n  - op: random_flip\n    apply_to: [primary, partner]\n");
  const SampleKey key{1, 2, 3};
  std::set<std::uint64_t> seeds{p.op_seed(0, InputSlot::kPrimary, key), p.op_seed(1, InputSlot::kPrimary, key),
                                p.op_seed(2, InputSlot::kPrimary, key), p.op_seed(2, InputSlot::kPartner, key),
                                p.op_seed(0, InputSlot::kPrimary, {2, 2, 3}), p.op_seed(0, InputSlot::kPrimary, {1, 3, 3}),
                                p.op_seed(0, InputSlot::kPrimary, {1, 2, 4})};
  EXPECT_EQ(seeds.size(), 7u);
  // The documented formula.
  const std::uint64_t base = sample_seed(1, 2, 3, SeedPurpose::kRandomFlip);
  EXPECT_EQ(p.op_seed(2, InputSlot::kPartner, key), mix64(mix64(base ^ 1) ^ 1));
  EXPECT_EQ(p.op_seed(0, InputSlot::kPrimary, key), mix64(mix64(base ^ 0) ^ 0));
}

TEST(PipelineSeeds, InsertingAnOpShiftsNoOtherStream) {
  const std::string tail = "  - op: target_mix\n    p_tm: 1\n  - op: shuffle\n";
  const auto a = pipeline_of("ops:\n  - op: random_flip\n" + tail);
  // An extra op of another type (a scaling by exactly 1) before the mix.
  const auto b = pipeline_of("ops:\n  - op: random_flip\n  - op: random_scaling\n    range: [1, 1]\n" + tail);
  for (std::uint64_t index = 0; index < 4; ++index) {
    const SampleKey key{5, 0, index};
    EXPECT_EQ(a.op_seed(1, InputSlot::kPrimary, key), b.op_seed(2, InputSlot::kPrimary, key));
    EXPECT_EQ(a.gate_seed(1, InputSlot::kPrimary, key), b.gate_seed(2, InputSlot::kPrimary, key));
    EXPECT_EQ(encode_sample(a.run(inputs_of(index), key).sample), encode_sample(b.run(inputs_of(index), key).sample));
  }
}

TEST(PipelineSeeds, AStreamKeyChangesTheDrawsButNotTheDecision) {
  const auto v0 = pipeline_of("ops:\n  - op: point_mixup\n    probability: 0.5\n");
  const auto v1 = pipeline_of("ops:\n  - op: point_mixup\n    probability: 0.5\n    stream: 1\n");
  int mixed = 0;
  for (std::uint64_t index = 0; index < 24; ++index) {
    const SampleKey key{3, 1, index};
    const auto r0 = v0.run(inputs_of(index), key);
    const auto r1 = v1.run(inputs_of(index), key);
    ASSERT_EQ(r0.trace[0].applied, r1.trace[0].applied);
    if (!r0.trace[0].applied) continue;
    ++mixed;
    EXPECT_NE(*r0.trace[0].lambda, *r1.trace[0].lambda);
  }
  EXPECT_GT(mixed, 4);
  EXPECT_LT(mixed, 20);
}

// ------------------------------------------------------------------ ops

// Every op alone, on a few samples: the invariants hold and the trace matches.
TEST(PipelineOps, EveryOpKeepsPointsBoxesAndOriginsConsistent) {
  std::vector<Frame> database{target_frame(7), target_frame(8)};
  const std::vector<std::string> ops = {
      "  - op: ldm\n    source: nuscenes_hdl32e\n    target: vlp16\n    min_points: 3\n",
      "  - op: intensity_normalization\n    apply_to: [primary, partner]\n",
      "  - op: random_flip\n    probability: 1\n",
      "  - op: random_rotation\n",
      "  - op: random_scaling\n",
      "  - op: random_translation\n    std: [0.5, 0.5, 0.1]\n",
      "  - op: gt_sampling\n    count: 3\n    max_candidates: 20\n",
      "  - op: target_mix\n    p_tm: 1\n",
      "  - op: target_mix\n    p_tm: 1\n    enhanced: false\n    paste: false\n    polar_mix: true\n",
      "  - op: point_cutmix\n    min_target_points: 100\n",
      "  - op: point_mixup\n",
      "  - op: range_crop\n    range: [-20, -30, -1, 30, 20, 1]\n",
      "  - op: shuffle\n    apply_to: [partner, primary]\n",
  };
  for (const auto& op : ops) {
    const auto p = pipeline_of("ops:\n" + op, database);
    for (std::uint64_t index = 0; index < 3; ++index) {
      SCOPED_TRACE(op + " sample " + std::to_string(index));
      SampleInputs in = inputs_of(index);
      const std::int64_t points_in = in.primary.frame.points.size();
      const auto r = p.run(std::move(in), {11, 0, index});
      expect_consistent(r.sample, "output");
      ASSERT_FALSE(r.trace.empty());
      EXPECT_EQ(r.trace[0].points_in, points_in);
      EXPECT_EQ(r.trace.back().points_out, r.sample.frame.points.size());
    }
  }
}

TEST(PipelineOps, AChainOfOpsKeepsEveryInvariantAfterEachOp) {
  std::vector<Frame> database{target_frame(9)};
  const std::string all =
      "ops:\n"
      "  - op: random_flip\n    apply_to: [primary, partner]\n"
      "  - op: random_rotation\n    apply_to: [primary, partner]\n"
      "  - op: random_scaling\n    apply_to: [primary, partner]\n"
      "  - op: gt_sampling\n    apply_to: partner\n    max_candidates: 10\n"
      "  - op: intensity_normalization\n    apply_to: [primary, partner]\n"
      "  - op: target_mix\n    p_tm: 1\n"
      "  - op: range_crop\n"
      "  - op: shuffle\n";
  const PipelineConfig config = parse(all);
  for (std::size_t prefix = 1; prefix <= config.ops.size(); ++prefix) {
    PipelineConfig head = config;
    head.ops.resize(prefix);
    const AugmentPipeline p(head, database);
    for (std::uint64_t index = 0; index < 3; ++index) {
      const auto r = p.run(inputs_of(index), {21, 4, index});
      expect_consistent(r.sample, "after ops[0.." + std::to_string(prefix - 1) + "], sample " + std::to_string(index));
    }
  }
}

TEST(PipelineOps, TargetMixPointsInSectorsAreTargetAndRemovedBoxesLeaveNoPoints) {
  const auto p = pipeline_of("ops:\n  - op: target_mix\n    p_tm: 1\n    paste: false\n");
  for (std::uint64_t index = 0; index < 6; ++index) {
    SampleInputs in = inputs_of(index);
    const std::vector<Box3D> source_boxes = in.primary.frame.boxes;
    const auto r = p.run(std::move(in), {2, 0, index});
    const auto& t = r.trace.at(0);
    ASSERT_TRUE(t.applied);
    ASSERT_EQ(t.sectors.size(), 3u);
    EXPECT_NEAR(sector_coverage(t.sectors), 3 * M_PI / 2, 1e-9);
    const SectorLookup lookup(t.sectors);
    const auto& q = r.sample.frame.points.xyzi;
    for (Eigen::Index i = 0; i < q.rows(); ++i) {
      const bool in_sector = lookup.index_of(q(i, 0), q(i, 1)) >= 0;
      EXPECT_EQ(r.sample.point_origin[static_cast<std::size_t>(i)], in_sector ? Origin::kTarget : Origin::kSource)
          << "point " << i;
    }
    // Enhanced, no paste: no box crosses a boundary ...
    for (const auto& b : r.sample.frame.boxes)
      for (const auto& s : t.sectors) EXPECT_NE(box_sector_relation(b, s), SectorRelation::kCut);
    // ... and no source point remains in a source box that was dropped.
    for (const auto& b : source_boxes) {
      const bool kept = std::any_of(r.sample.frame.boxes.begin(), r.sample.frame.boxes.end(),
                                    [&](const Box3D& o) { return o.center == b.center && o.size == b.size; });
      if (kept) continue;
      const auto inside = toda::data::points_in_box_mask(q, b);
      for (std::size_t i = 0; i < inside.size(); ++i)
        EXPECT_FALSE(inside[i] && r.sample.point_origin[i] == Origin::kSource) << "point " << i;
    }
  }
}

TEST(PipelineOps, TargetMixPasteMarksPastedPointsAndBoxes) {
  const auto p = pipeline_of("ops:\n  - op: target_mix\n    p_tm: 1\n");
  std::int64_t pasted = 0;
  for (std::uint64_t index = 0; index < 6; ++index) {
    const auto r = p.run(inputs_of(index), {2, 0, index});
    const SectorLookup lookup(r.trace[0].sectors);
    const auto& q = r.sample.frame.points.xyzi;
    for (Eigen::Index i = 0; i < q.rows(); ++i) {
      const Origin o = r.sample.point_origin[static_cast<std::size_t>(i)];
      if (lookup.index_of(q(i, 0), q(i, 1)) >= 0) {
        EXPECT_EQ(o, Origin::kTarget);
      } else {
        EXPECT_NE(o, Origin::kTarget);
      }
      // Intensity tags the scan a point came from (street_frame's tag).
      EXPECT_EQ(q(i, 3), o == Origin::kSource ? 0.25f : 0.75f);
    }
    for (std::size_t b = 0; b < r.sample.box_origin.size(); ++b)
      pasted += r.sample.box_origin[b] == Origin::kPasted ? 1 : 0;
    EXPECT_EQ(std::count(r.sample.box_origin.begin(), r.sample.box_origin.end(), Origin::kPasted),
              r.trace[0].pasted_boxes);
  }
  EXPECT_GT(pasted, 0);
}

TEST(PipelineOps, TargetMixProbabilityAndTheUnmixedSample) {
  const auto never_source = pipeline_of("ops:\n  - op: target_mix\n    p_tm: 0\n");
  const auto never_target = pipeline_of("ops:\n  - op: target_mix\n    p_tm: 0\n    unmixed: target\n");
  const auto r1 = never_source.run(inputs_of(1), {});
  EXPECT_FALSE(r1.trace[0].applied);
  EXPECT_EQ(encode_sample(r1.sample), encode_sample(make_sample(source_frame(1), Origin::kSource)));
  const auto r2 = never_target.run(inputs_of(1), {});
  EXPECT_EQ(encode_sample(r2.sample), encode_sample(make_sample(target_frame(1), Origin::kTarget)));
  // P_tm = 0.3 mixes about 30% of the samples.
  const auto sometimes = pipeline_of("ops:\n  - op: target_mix\n    p_tm: 0.3\n    paste: false\n");
  int mixed = 0;
  const SampleInputs in = inputs_of(3);
  for (std::uint64_t index = 0; index < 200; ++index) mixed += sometimes.run(in, {4, 0, index}).trace[0].applied ? 1 : 0;
  EXPECT_GT(mixed, 40);
  EXPECT_LT(mixed, 80);
}

TEST(PipelineOps, LdmKeepsASubsetAndDropsBoxesUnderTheMinimum) {
  const auto p = pipeline_of("ops:\n  - op: ldm\n    source: nuscenes_hdl32e\n    target: vlp16\n    min_points: 5\n");
  SampleInputs in = inputs_of(4);
  const Frame before = in.primary.frame;
  const auto r = p.run(std::move(in), {});
  const auto& out = r.sample.frame;
  EXPECT_LT(out.points.size(), before.points.size());
  EXPECT_GT(out.points.size(), 0);
  EXPECT_EQ(out.sensor, "vlp16");
  for (auto ring : out.points.ring) EXPECT_LT(ring, 16);
  for (const auto& b : out.boxes) EXPECT_GE(b.num_points, 5);
  // Rows are input rows in input order.
  Eigen::Index i = 0;
  for (Eigen::Index j = 0; j < out.points.xyzi.rows(); ++j, ++i) {
    while (i < before.points.xyzi.rows() && before.points.xyzi.row(i) != out.points.xyzi.row(j)) ++i;
    ASSERT_LT(i, before.points.xyzi.rows()) << "output point " << j << " is not an input point in order";
  }
  // A frame from another sensor is refused, naming both.
  const auto other = pipeline_of("ops:\n  - op: ldm\n    source: waymo_top\n    target: vlp16\n");
  const std::string m = error_of<std::invalid_argument>([&] { other.run(inputs_of(4), {}); });
  EXPECT_TRUE(has(m, "ops[0] (ldm) on primary")) << m;
  EXPECT_TRUE(has(m, "nuscenes_hdl32e") && has(m, "waymo_top")) << m;
}

TEST(PipelineOps, GtSamplingPastesWithoutCollisionsAndMarksThePaste) {
  std::vector<Frame> database{target_frame(30), target_frame(31), target_frame(32)};
  const auto p = pipeline_of("ops:\n  - op: gt_sampling\n    count: 4\n    max_candidates: 30\n    min_points: 10\n",
                             database);
  std::int64_t pasted = 0;
  for (std::uint64_t index = 0; index < 4; ++index) {
    const auto r = p.run(inputs_of(index), {6, 0, index});
    const auto& f = r.sample.frame;
    const auto n_before = source_frame(index).boxes.size();
    ASSERT_EQ(f.boxes.size(), n_before + static_cast<std::size_t>(r.trace[0].pasted_boxes));
    pasted += r.trace[0].pasted_boxes;
    for (std::size_t b = n_before; b < f.boxes.size(); ++b) {
      EXPECT_EQ(r.sample.box_origin[b], Origin::kPasted);
      EXPECT_GE(f.boxes[b].num_points, 10);
      for (std::size_t o = 0; o < f.boxes.size(); ++o)
        if (o != b) {
          EXPECT_EQ(toda::data::bev_iou(f.boxes[b], f.boxes[o]), 0.0);
        }
      const auto inside = toda::data::points_in_box_mask(f.points.xyzi, f.boxes[b]);
      for (std::size_t i = 0; i < inside.size(); ++i)
        if (inside[i]) {
          EXPECT_EQ(r.sample.point_origin[i], Origin::kPasted);
        }
    }
  }
  EXPECT_GT(pasted, 0);
  // Without labelled frames the op cannot be built.
  const std::string m = error_of<std::invalid_argument>([] { pipeline_of("ops:\n  - op: gt_sampling\n"); });
  EXPECT_TRUE(has(m, "ops[0] (gt_sampling)")) << m;
}

PointGradient gradient_for(const Frame& f) {
  PointGradient g(f.points.size(), 3);
  for (Eigen::Index i = 0; i < g.rows(); ++i) g.row(i) << 1.f + static_cast<float>(i % 3), -2.f, 0.5f;
  return g;
}

TEST(PipelineOps, AdversarialPerturbsPseudoLabelledFramesOnly) {
  const auto p = pipeline_of("ops:\n  - op: adversarial\n    score_threshold: 0.3\n    epsilon: 0.05\n");
  Frame f = source_frame(5);
  for (auto& b : f.boxes) b.score = 0.9f;
  // A labelled frame is returned untouched, gradient or not.
  SampleInputs labelled;
  labelled.primary = make_sample(f, Origin::kTarget, FrameLabels::kGroundTruth, gradient_for(f));
  const auto r0 = p.run(labelled, {1, 0, 0});
  EXPECT_FALSE(r0.trace[0].applied);
  EXPECT_EQ(encode_sample(r0.sample), encode_sample(make_sample(f, Origin::kTarget)));
  // A pseudo-labelled one is perturbed in its confident boxes; copies are marked.
  SampleInputs pseudo;
  pseudo.primary = make_sample(f, Origin::kTarget, FrameLabels::kPseudo, gradient_for(f));
  const auto r1 = p.run(pseudo, {1, 0, 0});
  EXPECT_TRUE(r1.trace[0].applied);
  EXPECT_EQ(r1.trace[0].perturbed_boxes, static_cast<std::int64_t>(f.boxes.size()));
  EXPECT_NE(encode_sample(r1.sample), encode_sample(make_sample(f, Origin::kTarget, FrameLabels::kPseudo)));
  EXPECT_FALSE(r1.sample.gradient);  // consumed
  expect_consistent(r1.sample, "perturbed");
  const auto added = std::count(r1.sample.point_origin.begin(), r1.sample.point_origin.end(), Origin::kAdded);
  EXPECT_LE(r1.sample.frame.points.size() - added, f.points.size());  // kept rows come from the input
  // Pseudo-labelled without a gradient: a clear error.
  SampleInputs missing;
  missing.primary = make_sample(f, Origin::kTarget, FrameLabels::kPseudo);
  const std::string m = error_of<DatasetError>([&] { p.run(missing, {}); });
  EXPECT_TRUE(has(m, "ops[0] (adversarial) on primary") && has(m, "gradient")) << m;
}

TEST(PipelineOps, PointMixUpKeepsTheLambdaShares) {
  const auto p = pipeline_of("ops:\n  - op: point_mixup\n    lambda: 0.3\n");
  SampleInputs in = inputs_of(8);
  in.primary.labels = FrameLabels::kPseudo;
  const std::int64_t n1 = in.primary.frame.points.size();
  const auto r = p.run(std::move(in), {});
  const auto k1 = static_cast<std::int64_t>(std::floor(0.3 * static_cast<double>(n1)));
  for (std::int64_t i = 0; i < r.sample.frame.points.size(); ++i)
    EXPECT_EQ(r.sample.point_origin[static_cast<std::size_t>(i)], i < k1 ? Origin::kSource : Origin::kTarget);
  EXPECT_EQ(*r.trace[0].lambda, 0.3);
  EXPECT_EQ(r.sample.labels, FrameLabels::kPseudo);  // mixed with a pseudo-labelled frame
}

// After a mix the origins differ per point; crop and shuffle must carry them
// with their points.
TEST(PipelineOps, CropAndShuffleCarryMixedOrigins) {
  const auto mix = pipeline_of("ops:\n  - op: target_mix\n    p_tm: 1\n");
  const auto all = pipeline_of(
      "ops:\n  - op: target_mix\n    p_tm: 1\n  - op: range_crop\n    range: [-30, -25, -1, 25, 30, 1]\n"
      "  - op: shuffle\n");
  for (std::uint64_t index = 0; index < 3; ++index) {
    const SampleKey key{8, 1, index};
    const auto mixed = mix.run(inputs_of(index), key);
    std::map<std::vector<float>, Origin> origin_of;
    const auto& m = mixed.sample.frame.points.xyzi;
    for (Eigen::Index i = 0; i < m.rows(); ++i)
      origin_of[{m(i, 0), m(i, 1), m(i, 2), m(i, 3)}] = mixed.sample.point_origin[static_cast<std::size_t>(i)];
    const auto r = all.run(inputs_of(index), key);
    const auto& q = r.sample.frame.points.xyzi;
    ASSERT_GT(q.rows(), 0);
    for (Eigen::Index i = 0; i < q.rows(); ++i) {
      EXPECT_TRUE(q(i, 0) >= -30.f && q(i, 0) <= 25.f && q(i, 1) >= -25.f && q(i, 1) <= 30.f);
      EXPECT_EQ(origin_of.at({q(i, 0), q(i, 1), q(i, 2), q(i, 3)}), r.sample.point_origin[static_cast<std::size_t>(i)]);
    }
    EXPECT_EQ(r.sample.box_origin.size(), r.sample.frame.boxes.size());
  }
}

// Origins that differ point by point survive the ops that trace by value
// (ldm keeps an ordered subset, point_mixup a shuffled one).
TEST(PipelineOps, PerPointOriginsSurviveLdmAndPointMixUp) {
  auto tagged = [](std::uint64_t seed) {
    Sample s = make_sample(source_frame(seed), Origin::kSource);
    for (std::int64_t i = 0; i < s.frame.points.size(); ++i) {
      s.frame.points.xyzi(i, 3) = static_cast<float>(i);  // the row, exactly
      s.point_origin[static_cast<std::size_t>(i)] = i % 3 == 0 ? Origin::kPasted : Origin::kSource;
    }
    return s;
  };
  const auto ldm = pipeline_of("ops:\n  - op: ldm\n    source: nuscenes_hdl32e\n    target: vlp16\n");
  const auto mixup = pipeline_of("ops:\n  - op: point_mixup\n    lambda: 0.6\n");
  for (std::uint64_t seed = 0; seed < 3; ++seed) {
    SampleInputs in = inputs_of(seed);
    in.primary = tagged(seed);
    for (const auto* p : {&ldm, &mixup}) {
      const auto r = p->run(in, {1, 2, seed});
      const auto& q = r.sample.frame.points.xyzi;
      std::int64_t from_primary = 0;
      for (Eigen::Index i = 0; i < q.rows(); ++i) {
        const Origin o = r.sample.point_origin[static_cast<std::size_t>(i)];
        if (o == Origin::kTarget) continue;  // the partner's points (point_mixup)
        ++from_primary;
        const auto row = static_cast<std::int64_t>(q(i, 3));
        EXPECT_EQ(o, row % 3 == 0 ? Origin::kPasted : Origin::kSource) << "output point " << i;
      }
      EXPECT_GT(from_primary, 100);
    }
  }
}

TEST(PipelineOps, ShuffleIsRangeCropsShufflePoints) {
  const auto p = pipeline_of("ops:\n  - op: shuffle\n");
  const SampleKey key{3, 3, 3};
  Frame expected = source_frame(2);
  SampleRng rng(p.op_seed(0, InputSlot::kPrimary, key));
  shuffle_points(expected, rng);
  const auto r = p.run(inputs_of(2), key);
  EXPECT_EQ(encode_sample(r.sample), encode_sample(make_sample(expected, Origin::kSource)));
}

TEST(PipelineOps, GlobalOpsRecordTheirTransform) {
  const auto p = pipeline_of("ops:\n  - op: random_flip\n    axes: [x]\n    probability: 1\n");
  const Frame f = source_frame(3);
  const auto r = p.run(inputs_of(3), {});
  ASSERT_TRUE(r.trace[0].transform);
  EXPECT_TRUE(r.trace[0].transform->flip_x);
  EXPECT_FALSE(r.trace[0].transform->flip_y);
  const auto& q = r.sample.frame.points.xyzi;
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    EXPECT_EQ(q(i, 0), f.points.xyzi(i, 0));
    EXPECT_EQ(q(i, 1), -f.points.xyzi(i, 1));
  }
  const auto rot = pipeline_of("ops:\n  - op: random_rotation\n    range_deg: [30, 30]\n");
  const auto r2 = rot.run(inputs_of(3), {});
  EXPECT_NEAR(r2.trace[0].transform->rotation, M_PI / 6, 1e-12);
  EXPECT_NEAR(r2.sample.frame.boxes[0].heading, toda::data::wrap_angle(f.boxes[0].heading + M_PI / 6), 1e-9);
}

// ------------------------------------------------------------------ bad input

TEST(PipelineRun, BadInputsAreRefusedWithTheirLocation) {
  const auto p = pipeline_of("ops:\n  - op: target_mix\n    p_tm: 1\n");
  SampleInputs nan = inputs_of(1);
  nan.primary.frame.points.xyzi(5, 1) = std::numeric_limits<float>::quiet_NaN();
  std::string m = error_of<DatasetError>([&] { p.run(nan, {}); });
  EXPECT_TRUE(has(m, "primary") && has(m, "point 5")) << m;

  SampleInputs empty = inputs_of(1);
  empty.partner->frame.points = {};
  empty.partner->point_origin.clear();
  m = error_of<DatasetError>([&] { p.run(empty, {}); });
  EXPECT_TRUE(has(m, "partner") && has(m, "no points")) << m;

  SampleInputs bad_box = inputs_of(1);
  bad_box.primary.frame.boxes[2].size.x() = std::numeric_limits<double>::infinity();
  m = error_of<DatasetError>([&] { p.run(bad_box, {}); });
  EXPECT_TRUE(has(m, "box 2")) << m;

  SampleInputs short_gradient = inputs_of(1);
  short_gradient.primary.gradient = PointGradient::Zero(3, 3);
  m = error_of<DatasetError>([&] { p.run(short_gradient, {}); });
  EXPECT_TRUE(has(m, "gradient has 3 rows")) << m;

  SampleInputs alone;
  alone.primary = make_sample(source_frame(1), Origin::kSource);
  m = error_of<std::invalid_argument>([&] { p.run(alone, {}); });
  EXPECT_TRUE(has(m, "test.yaml: ops[0] (target_mix)") && has(m, "partner")) << m;

  SampleInputs ring = inputs_of(1);
  ring.primary.frame.points.ring.pop_back();
  m = error_of<DatasetError>([&] { p.run(ring, {}); });
  EXPECT_TRUE(has(m, "ring")) << m;
}

}  // namespace
}  // namespace toda::augment
