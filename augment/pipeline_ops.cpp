#include "augment/pipeline_ops.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <unordered_map>

#include "augment/data/dataset.h"
#include "augment/data/geometry.h"
#include "augment/distribution_matching.h"
#include "augment/intensity_normalization.h"
#include "augment/point_mixup.h"
#include "augment/random_draws.h"
#include "augment/range_crop.h"
#include "augment/target_mix.h"

namespace toda::augment {

namespace {

using toda::data::Box3D;
using toda::data::DatasetError;
using toda::data::Frame;
using toda::data::PointMatrix;

constexpr double kDegToRad = M_PI / 180.0;

// ------------------------------------------------------------ provenance

std::optional<Origin> uniform_origin(const std::vector<Origin>& v) {
  if (v.empty()) return std::nullopt;
  for (Origin o : v)
    if (o != v.front()) return std::nullopt;
  return v.front();
}

[[noreturn]] void lost_track(const char* op, const std::string& what) {
  throw std::logic_error(std::string(op) + ": cannot trace " + what + " back to the input");
}

bool same_point(const PointMatrix& a, Eigen::Index i, const PointMatrix& b, Eigen::Index j, bool with_z) {
  const float* p = a.data() + 4 * i;
  const float* q = b.data() + 4 * j;
  if (with_z) return std::memcmp(p, q, 4 * sizeof(float)) == 0;
  return std::memcmp(p, q, 2 * sizeof(float)) == 0 && std::memcmp(p + 3, q + 3, sizeof(float)) == 0;
}

// Origins of `out`, whose rows are a subset of `in`'s rows in input order
// (bit-identical, z aside when !with_z).
std::vector<Origin> subset_point_origins(const PointMatrix& in, const std::vector<Origin>& origin,
                                         const PointMatrix& out, bool with_z, const char* op) {
  if (const auto u = uniform_origin(origin)) return std::vector<Origin>(static_cast<std::size_t>(out.rows()), *u);
  std::vector<Origin> result(static_cast<std::size_t>(out.rows()));
  Eigen::Index i = 0;
  for (Eigen::Index j = 0; j < out.rows(); ++j, ++i) {
    while (i < in.rows() && !same_point(in, i, out, j, with_z)) ++i;
    if (i == in.rows()) lost_track(op, "output point " + std::to_string(j));
    result[static_cast<std::size_t>(j)] = origin[static_cast<std::size_t>(i)];
  }
  return result;
}

bool same_box(const Box3D& a, const Box3D& b, bool with_z) {
  return a.center.x() == b.center.x() && a.center.y() == b.center.y() && (!with_z || a.center.z() == b.center.z()) &&
         a.size == b.size && a.heading == b.heading;
}

// The same for boxes.
std::vector<Origin> subset_box_origins(const std::vector<Box3D>& in, const std::vector<Origin>& origin,
                                       const std::vector<Box3D>& out, bool with_z, const char* op) {
  if (const auto u = uniform_origin(origin)) return std::vector<Origin>(out.size(), *u);
  std::vector<Origin> result(out.size());
  std::size_t i = 0;
  for (std::size_t j = 0; j < out.size(); ++j, ++i) {
    while (i < in.size() && !same_box(in[i], out[j], with_z)) ++i;
    if (i == in.size()) lost_track(op, "output box " + std::to_string(j));
    result[j] = origin[i];
  }
  return result;
}

struct PointKey {
  std::uint64_t a = 0, b = 0;
  bool operator==(const PointKey& o) const { return a == o.a && b == o.b; }
};
struct PointKeyHash {
  std::size_t operator()(const PointKey& k) const { return static_cast<std::size_t>(mix64(k.a ^ mix64(k.b))); }
};
PointKey key_of(const PointMatrix& m, Eigen::Index row) {
  PointKey k;
  std::memcpy(&k.a, m.data() + 4 * row, 8);
  std::memcpy(&k.b, m.data() + 4 * row + 2, 8);
  return k;
}

// Origins of out rows [begin, end), each a (shuffled) row of `in`, found by value.
void origins_by_value(const PointMatrix& in, const std::vector<Origin>& origin, const PointMatrix& out,
                      Eigen::Index begin, Eigen::Index end, std::vector<Origin>& result, const char* op) {
  if (const auto u = uniform_origin(origin)) {
    std::fill(result.begin() + begin, result.begin() + end, *u);
    return;
  }
  std::unordered_map<PointKey, Origin, PointKeyHash> by_value;
  by_value.reserve(static_cast<std::size_t>(in.rows()));
  for (Eigen::Index i = 0; i < in.rows(); ++i) by_value.emplace(key_of(in, i), origin[static_cast<std::size_t>(i)]);
  for (Eigen::Index j = begin; j < end; ++j) {
    const auto it = by_value.find(key_of(out, j));
    if (it == by_value.end()) lost_track(op, "output point " + std::to_string(j));
    result[static_cast<std::size_t>(j)] = it->second;
  }
}

FrameLabels merged_labels(const Sample& a, const Sample& b) {
  return a.labels == FrameLabels::kPseudo || b.labels == FrameLabels::kPseudo ? FrameLabels::kPseudo
                                                                            : FrameLabels::kGroundTruth;
}

// ------------------------------------------------------------ the ops

void run_ldm(const LdmParams& p, const OpResources& res, Sample& s) {
  const auto& source = *res.ldm_source;
  const auto& target = *res.ldm_target;
  if (!s.frame.sensor.empty() && s.frame.sensor != source.name)
    throw std::invalid_argument("ldm: frame '" + s.frame.frame_id + "' was taken with sensor '" + s.frame.sensor +
                                "', but the op converts from '" + source.name + "'");
  LdmOptions o;
  o.mode = p.mode;
  o.row_ratio = p.row_ratio;
  o.column_ratio = p.column_ratio;
  o.min_points = p.min_points;
  o.shift_mount_height = p.shift_mount_height;
  o.apply_target_range = p.target_range;
  Frame out = convert_to_target_sensor(s.frame, source, target, o);
  s.point_origin = subset_point_origins(s.frame.points.xyzi, s.point_origin, out.points.xyzi, !p.shift_mount_height, "ldm");
  s.box_origin = subset_box_origins(s.frame.boxes, s.box_origin, out.boxes, !p.shift_mount_height, "ldm");
  s.frame = std::move(out);
}

void run_intensity(const IntensityParams& p, Sample& s) {
  IntensityNormalizationOptions o = intensity_options_for(s.frame.dataset);
  if (p.tanh != TanhChoice::kAuto) o.apply_tanh = p.tanh == TanhChoice::kOn;
  o.divide_by_max = p.divide_by_max;
  normalize_intensity(s.frame.points, o);
}

GlobalTransform draw_transform(const OpParams& params, SampleRng& rng) {
  GlobalTransform t;
  if (const auto* p = std::get_if<FlipParams>(&params)) {
    const bool fx = bernoulli(rng, p->probability);  // both draws always happen
    const bool fy = bernoulli(rng, p->probability);
    t.flip_x = p->x && fx;
    t.flip_y = p->y && fy;
  } else if (const auto* p = std::get_if<RotationParams>(&params)) {
    t.rotation = uniform(rng, p->min_deg * kDegToRad, p->max_deg * kDegToRad);
  } else if (const auto* p = std::get_if<ScalingParams>(&params)) {
    t.scale = uniform(rng, p->min, p->max);
  } else if (const auto* p = std::get_if<TranslationParams>(&params)) {
    for (int a = 0; a < 3; ++a) t.translation[a] = p->std_m[static_cast<std::size_t>(a)] * standard_normal(rng);
  }
  return t;
}

void run_gt_sampling(const GtSamplingParams& p, const OpResources& res, Sample& s, SampleRng& rng, OpTrace& trace) {
  GtSampleOptions o;
  o.cls = p.cls;
  o.count = p.count;
  o.max_candidates = p.max_candidates;
  GtSampleInfo info;
  Frame out = paste_gt_samples(s.frame, *res.database, o, rng, &info);
  const std::size_t pasted = info.pasted_entries.size();
  trace.pasted_boxes = static_cast<std::int64_t>(pasted);
  if (pasted > 0) {
    const std::vector<Box3D> pasted_boxes(out.boxes.end() - static_cast<std::ptrdiff_t>(pasted), out.boxes.end());
    const auto owner = toda::data::box_index_of_points(s.frame.points.xyzi, pasted_boxes);
    std::vector<Origin> origin;
    origin.reserve(static_cast<std::size_t>(out.points.size()));
    for (std::size_t i = 0; i < owner.size(); ++i)
      if (owner[i] < 0) origin.push_back(s.point_origin[i]);
    if (static_cast<std::int64_t>(origin.size()) > out.points.size()) lost_track("gt_sampling", "the kept points");
    origin.resize(static_cast<std::size_t>(out.points.size()), Origin::kPasted);
    s.point_origin = std::move(origin);
    s.box_origin.resize(out.boxes.size(), Origin::kPasted);
  }
  s.frame = std::move(out);
}

void run_target_mix(const TargetMixParams& p, SampleInputs& inputs, InputSlot with, SampleRng& rng, SampleRng& gate,
                    OpTrace& trace) {
  Sample& primary = inputs.primary;
  const Sample& partner = inputs.at(with);
  if (!bernoulli(gate, p.p_tm)) {
    trace.applied = false;
    if (p.unmixed == UnmixedSample::kTarget) primary = partner;
    return;
  }
  TargetMixOptions o;
  o.sectors = p.k;
  o.sector_width = p.width_deg * kDegToRad;
  o.probability = p.p_tm;
  o.enhanced = p.enhanced;
  o.instance_paste = p.paste;
  o.polar_mix = p.polar_mix;
  o.max_tries = p.max_tries;
  o.min_points = p.min_points;
  TargetMixInfo info;
  Frame out = target_mix(primary.frame, partner.frame, o, rng, &info);

  const SectorLookup lookup(info.sectors);
  std::vector<Origin> point_origin(info.point_from_target.size());
  for (std::size_t j = 0; j < point_origin.size(); ++j) {
    const auto row = static_cast<std::size_t>(info.point_index[j]);
    if (!info.point_from_target[j]) {
      point_origin[j] = primary.point_origin[row];
    } else {
      const auto& q = out.points.xyzi;
      const bool in_sector = lookup.index_of(q(static_cast<Eigen::Index>(j), 0), q(static_cast<Eigen::Index>(j), 1)) >= 0;
      point_origin[j] = in_sector ? partner.point_origin[row] : Origin::kPasted;
    }
  }
  std::vector<Origin> box_origin(out.boxes.size());
  for (std::size_t b = 0; b < box_origin.size(); ++b) {
    const auto idx = static_cast<std::size_t>(info.box_index[b]);
    if (!info.box_from_target[b]) {
      box_origin[b] = primary.box_origin[idx];
    } else {
      box_origin[b] = info.box_pasted[b] ? Origin::kPasted : partner.box_origin[idx];
      trace.pasted_boxes += info.box_pasted[b] ? 1 : 0;
    }
  }
  trace.sectors = info.sectors;
  primary.labels = merged_labels(primary, partner);
  primary.frame = std::move(out);
  primary.point_origin = std::move(point_origin);
  primary.box_origin = std::move(box_origin);
}

void run_point_cutmix(const PointCutMixParams& p, SampleInputs& inputs, InputSlot with, SampleRng& rng,
                      SampleRng& gate, OpTrace& trace) {
  Sample& primary = inputs.primary;
  const Sample& partner = inputs.at(with);
  if (!bernoulli(gate, p.probability)) {
    trace.applied = false;
    return;
  }
  PointCutMixOptions o;
  o.xy_range = Eigen::Vector2d(p.xy_range[0], p.xy_range[1]);
  o.min_scale = p.min_scale;
  o.max_scale = p.max_scale;
  o.min_side_ratio = p.min_side_ratio;
  o.min_target_points = p.min_target_points;
  o.max_tries = p.max_tries;
  PointCutMixInfo info;
  Frame out = point_cutmix(primary.frame, partner.frame, o, rng, &info);
  const BevRect& rect = info.rect;

  // Target points inside the rectangle, then source points outside; source
  // boxes with no corner inside, then target boxes with one (point_cutmix.h).
  std::vector<Origin> point_origin;
  point_origin.reserve(static_cast<std::size_t>(out.points.size()));
  const auto& tp = partner.frame.points.xyzi;
  for (Eigen::Index i = 0; i < tp.rows(); ++i)
    if (rect.contains(tp(i, 0), tp(i, 1))) point_origin.push_back(partner.point_origin[static_cast<std::size_t>(i)]);
  const auto& sp = primary.frame.points.xyzi;
  for (Eigen::Index i = 0; i < sp.rows(); ++i)
    if (!rect.contains(sp(i, 0), sp(i, 1))) point_origin.push_back(primary.point_origin[static_cast<std::size_t>(i)]);
  if (static_cast<std::int64_t>(point_origin.size()) != out.points.size()) lost_track("point_cutmix", "the points");
  auto corner_inside = [&](const Box3D& b) {
    const auto c = toda::data::bev_corners(b);
    for (int k = 0; k < 4; ++k)
      if (rect.contains(c(k, 0), c(k, 1))) return true;
    return false;
  };
  std::vector<Origin> box_origin;
  for (std::size_t b = 0; b < primary.frame.boxes.size(); ++b)
    if (!corner_inside(primary.frame.boxes[b])) box_origin.push_back(primary.box_origin[b]);
  for (std::size_t b = 0; b < partner.frame.boxes.size(); ++b)
    if (corner_inside(partner.frame.boxes[b])) box_origin.push_back(partner.box_origin[b]);
  if (box_origin.size() != out.boxes.size()) lost_track("point_cutmix", "the boxes");
  trace.cutmix_rect = rect;
  primary.labels = merged_labels(primary, partner);
  primary.frame = std::move(out);
  primary.point_origin = std::move(point_origin);
  primary.box_origin = std::move(box_origin);
}

void run_point_mixup(const PointMixUpParams& p, SampleInputs& inputs, InputSlot with, SampleRng& rng,
                     SampleRng& gate, OpTrace& trace) {
  Sample& primary = inputs.primary;
  const Sample& partner = inputs.at(with);
  if (!bernoulli(gate, p.probability)) {
    trace.applied = false;
    return;
  }
  PointMixUpOptions o;
  o.margin = p.margin;
  o.lambda = p.lambda;
  PointMixUpInfo info;
  Frame out = point_mixup(primary.frame, partner.frame, o, rng, &info);
  const auto k1 = static_cast<Eigen::Index>(info.kept_frame1);
  const auto k2 = static_cast<Eigen::Index>(info.kept_frame2);
  if (k1 + k2 != out.points.size()) lost_track("point_mixup", "the points");
  std::vector<Origin> point_origin(static_cast<std::size_t>(out.points.size()));
  origins_by_value(primary.frame.points.xyzi, primary.point_origin, out.points.xyzi, 0, k1, point_origin, "point_mixup");
  origins_by_value(partner.frame.points.xyzi, partner.point_origin, out.points.xyzi, k1, k1 + k2, point_origin,
                   "point_mixup");
  std::vector<Origin> box_origin = primary.box_origin;
  std::size_t next_dropped = 0;
  for (std::size_t b = 0; b < partner.frame.boxes.size(); ++b) {
    if (next_dropped < info.dropped_frame2_boxes.size() &&
        info.dropped_frame2_boxes[next_dropped] == static_cast<int>(b)) {
      ++next_dropped;
      continue;
    }
    box_origin.push_back(partner.box_origin[b]);
  }
  if (box_origin.size() != out.boxes.size()) lost_track("point_mixup", "the boxes");
  trace.lambda = info.lambda;
  primary.labels = merged_labels(primary, partner);
  primary.frame = std::move(out);
  primary.point_origin = std::move(point_origin);
  primary.box_origin = std::move(box_origin);
}

void run_range_crop(const RangeCropParams& p, Sample& s) {
  PointCloudRange range;
  range.min = Eigen::Vector3d(p.range[0], p.range[1], p.range[2]);
  range.max = Eigen::Vector3d(p.range[3], p.range[4], p.range[5]);
  const std::vector<bool> keep = points_in_range_mask(s.frame.points.xyzi, range);
  Frame out = crop_to_range(s.frame, range);
  std::vector<Origin> point_origin;
  point_origin.reserve(static_cast<std::size_t>(out.points.size()));
  for (std::size_t i = 0; i < keep.size(); ++i)
    if (keep[i]) point_origin.push_back(s.point_origin[i]);
  std::vector<Origin> box_origin;
  for (std::size_t b = 0; b < s.frame.boxes.size(); ++b)
    if (range.contains_bev(s.frame.boxes[b].center.x(), s.frame.boxes[b].center.y()))
      box_origin.push_back(s.box_origin[b]);
  if (static_cast<std::int64_t>(point_origin.size()) != out.points.size() || box_origin.size() != out.boxes.size())
    lost_track("range_crop", "the points or boxes");
  s.frame = std::move(out);
  s.point_origin = std::move(point_origin);
  s.box_origin = std::move(box_origin);
}

// The same permutation as range_crop.h's shuffle_points (random_permutation
// on the same stream), applied to the origins too.
void run_shuffle(Sample& s, SampleRng& rng) {
  const auto order = random_permutation(s.frame.points.size(), rng);
  s.frame.points = s.frame.points.gather(order);
  std::vector<Origin> origin(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) origin[k] = s.point_origin[static_cast<std::size_t>(order[k])];
  s.point_origin = std::move(origin);
}

void run_adversarial(const AdversarialParams& p, Sample& s, InputSlot slot, SampleRng& rng, OpTrace& trace) {
  if (s.labels == FrameLabels::kGroundTruth) {  // labelled frames are never perturbed
    trace.applied = false;
    return;
  }
  if (!s.gradient)
    throw DatasetError("adversarial: the pseudo-labelled " + std::string(to_string(slot)) + " frame '" +
                       s.frame.frame_id + "' carries no loss gradient");
  AdversarialOptions o;
  o.score_threshold = p.score_threshold;
  o.fraction_mode = p.fraction_mode;
  o.fixed_fraction = p.fraction;
  o.fraction_levels = p.fraction_levels;
  o.epsilon = p.epsilon;
  o.min_points_to_remove = p.min_points_to_remove;
  AdversarialInfo info;
  Frame out = perturb(s.frame, *s.gradient, s.frame.boxes, o, rng, &info);
  // Output: the input rows minus the removed ones, then one copy per added row.
  std::vector<bool> removed(static_cast<std::size_t>(s.frame.points.size()), false);
  std::size_t added = 0;
  for (const auto& record : info.boxes) {
    if (record.op == AdversarialOp::kRemove)
      for (std::int64_t row : record.subset) removed[static_cast<std::size_t>(row)] = true;
    if (record.op == AdversarialOp::kAdd) added += record.subset.size();
  }
  std::vector<Origin> origin;
  origin.reserve(static_cast<std::size_t>(out.points.size()));
  for (std::size_t i = 0; i < removed.size(); ++i)
    if (!removed[i]) origin.push_back(s.point_origin[i]);
  origin.resize(origin.size() + added, Origin::kAdded);
  if (static_cast<std::int64_t>(origin.size()) != out.points.size() || out.boxes.size() != s.frame.boxes.size())
    lost_track("adversarial", "the points");
  trace.perturbed_boxes = static_cast<std::int64_t>(info.boxes.size());
  s.frame = std::move(out);
  s.point_origin = std::move(origin);
}

}  // namespace

void apply_op(const OpConfig& op, const OpResources& resources, SampleInputs& inputs, InputSlot slot, SampleRng& rng,
              SampleRng& gate, OpTrace& trace) {
  const OpSpec& spec = op_spec(op.type);
  Sample& s = inputs.at(slot);
  trace.type = op.type;
  trace.slot = slot;
  trace.points_in = s.frame.points.size();
  trace.boxes_in = s.frame.boxes.size();
  switch (op.type) {
    case OpType::kLdm: run_ldm(std::get<LdmParams>(op.params), resources, s); break;
    case OpType::kIntensityNormalization: run_intensity(std::get<IntensityParams>(op.params), s); break;
    case OpType::kRandomFlip:
    case OpType::kRandomRotation:
    case OpType::kRandomScaling:
    case OpType::kRandomTranslation: {
      const GlobalTransform t = draw_transform(op.params, rng);
      apply_to_frame(s.frame, t);
      recount_box_points(s.frame);  // a point on a face may round across it
      trace.transform = t;
      break;
    }
    case OpType::kGtSampling:
      run_gt_sampling(std::get<GtSamplingParams>(op.params), resources, s, rng, trace);
      break;
    case OpType::kTargetMix: run_target_mix(std::get<TargetMixParams>(op.params), inputs, op.with, rng, gate, trace); break;
    case OpType::kPointCutMix:
      run_point_cutmix(std::get<PointCutMixParams>(op.params), inputs, op.with, rng, gate, trace);
      break;
    case OpType::kPointMixUp:
      run_point_mixup(std::get<PointMixUpParams>(op.params), inputs, op.with, rng, gate, trace);
      break;
    case OpType::kRangeCrop: run_range_crop(std::get<RangeCropParams>(op.params), s); break;
    case OpType::kShuffle: run_shuffle(s, rng); break;
    case OpType::kAdversarial: run_adversarial(std::get<AdversarialParams>(op.params), s, slot, rng, trace); break;
  }
  // The gradient's rows belong to the points as loaded; adversarial consumed it.
  if (spec.changes_points) s.gradient.reset();
  trace.points_out = s.frame.points.size();
  trace.boxes_out = s.frame.boxes.size();
}

}  // namespace toda::augment
