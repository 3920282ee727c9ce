#include "worker/stages/advmix_sampler.h"

#include <Eigen/LU>

#include <algorithm>
#include <stdexcept>
#include <utility>

#include "augment/global_augment.h"
#include "augment/pipeline_sample.h"
#include "augment/random_draws.h"
#include "augment/sample_seed.h"
#include "worker/stages/nonempty_sample.h"

namespace toda::stages {
namespace {

using toda::augment::InputSlot;
using toda::augment::OpConfig;
using toda::augment::OpType;
using toda::augment::PipelineConfig;


void drop_ops(PipelineConfig& config, OpType type) {
  config.ops.erase(std::remove_if(config.ops.begin(), config.ops.end(),
                                  [type](const OpConfig& op) { return op.type == type; }),
                   config.ops.end());
}

std::ptrdiff_t single_op(const PipelineConfig& config, OpType type, const std::string& what) {
  std::ptrdiff_t found = -1;
  for (std::size_t i = 0; i < config.ops.size(); ++i) {
    if (config.ops[i].type != type) continue;
    if (found >= 0) throw std::invalid_argument(config.origin + ": more than one " + what + " op");
    found = static_cast<std::ptrdiff_t>(i);
  }
  return found;
}

// The 4x4 similarity that a global transform applies to points (derived
// from apply_to_boxes on basis points, in double).
Eigen::Matrix4d similarity_of(const toda::augment::GlobalTransform& t) {
  std::vector<toda::data::Box3D> basis(4);
  basis[1].center = Eigen::Vector3d::UnitX();
  basis[2].center = Eigen::Vector3d::UnitY();
  basis[3].center = Eigen::Vector3d::UnitZ();
  toda::augment::apply_to_boxes(basis, t);
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (int k = 0; k < 3; ++k) m.block<3, 1>(0, k) = basis[static_cast<std::size_t>(k) + 1].center - basis[0].center;
  m.block<3, 1>(0, 3) = basis[0].center;
  return m;
}

}  // namespace

AdvMixSampler::AdvMixSampler(PipelineConfig am_view, PipelineConfig pm_view, FrameList unlabelled,
                             FrameList labelled, std::shared_ptr<const toda::augment::PseudoLabelArtifactReader> artifact,
                             AdvMixSamplerOptions options)
    : options_(options), unlabelled_(std::move(unlabelled)), labelled_(std::move(labelled)),
      artifact_(std::move(artifact)) {
  const std::string where = "AdvMix sampler (" + am_view.origin + ", " + pm_view.origin + ")";
  if (!unlabelled_ || unlabelled_->empty()) throw std::invalid_argument(where + ": no unlabelled target frames");
  if (!labelled_ || labelled_->empty()) throw std::invalid_argument(where + ": no labelled target frames");
  if (!artifact_) throw std::invalid_argument(where + ": no pseudo-label artifact");
  if (!(options_.labelled_probability >= 0 && options_.labelled_probability <= 1)) {
    throw std::invalid_argument(where + ": labelled_probability must be in [0, 1]");
  }
  if (options_.p_am && !(*options_.p_am >= 0 && *options_.p_am <= 1)) {
    throw std::invalid_argument(where + ": p_am must be in [0, 1]");
  }
  if (single_op(pm_view, OpType::kAdversarial, "adversarial") >= 0) {
    throw std::invalid_argument(pm_view.origin + ": the clean D_PM view must not hold an adversarial op");
  }
  if (!options_.adversarial) drop_ops(am_view, OpType::kAdversarial);
  if (options_.adversarial && single_op(am_view, OpType::kAdversarial, "adversarial") < 0) {
    throw std::invalid_argument(am_view.origin + ": adversarial is on, but the D_AM view has no adversarial op");
  }
  if (!options_.mixup) {
    drop_ops(am_view, OpType::kPointMixUp);
    drop_ops(pm_view, OpType::kPointMixUp);
  }
  if (options_.p_am) {
    for (PipelineConfig* c : {&am_view, &pm_view})
      for (auto& op : c->ops)
        if (op.type == OpType::kPointMixUp) std::get<toda::augment::PointMixUpParams>(op.params).probability = *options_.p_am;
  }
  am_mixup_op_ = single_op(am_view, OpType::kPointMixUp, "point_mixup");
  const std::ptrdiff_t pm_mixup = single_op(pm_view, OpType::kPointMixUp, "point_mixup");
  if ((am_mixup_op_ >= 0) != (pm_mixup >= 0)) {
    throw std::invalid_argument(where + ": both views or neither must hold a point_mixup op");
  }
  if (am_mixup_op_ >= 0) {
    p_am_ = std::get<toda::augment::PointMixUpParams>(am_view.ops[static_cast<std::size_t>(am_mixup_op_)].params).probability;
    const double pm_p = std::get<toda::augment::PointMixUpParams>(pm_view.ops[static_cast<std::size_t>(pm_mixup)].params).probability;
    if (pm_p != p_am_) throw std::invalid_argument(where + ": the two views' point_mixup probabilities differ");
  }
  for (const auto& f : *unlabelled_) {
    if (!artifact_->contains(f.frame_id)) {
      throw std::invalid_argument(where + ": the pseudo-label artifact has no record of frame '" + f.frame_id + "'");
    }
  }
  am_ = std::make_unique<toda::augment::AugmentPipeline>(std::move(am_view), *labelled_);
  pm_ = std::make_unique<toda::augment::AugmentPipeline>(std::move(pm_view), *labelled_);
}

bool AdvMixSampler::mixes(std::uint64_t epoch, std::uint64_t index) const {
  if (am_mixup_op_ < 0) return false;
  toda::augment::SampleRng gate(
      am_->gate_seed(static_cast<std::size_t>(am_mixup_op_), InputSlot::kPrimary, {options_.seed, epoch, index}));
  return toda::augment::bernoulli(gate, p_am_);
}

bool AdvMixSampler::primary_is_labelled(std::uint64_t epoch, std::uint64_t index) const {
  if (mixes(epoch, index)) return false;
  toda::augment::SampleRng rng(
      toda::augment::sample_seed(options_.seed, epoch, index, toda::augment::SeedPurpose::kPointMixUp) ^
      kAdvMixLabelledSalt);
  return toda::augment::bernoulli(rng, options_.labelled_probability);
}

std::size_t AdvMixSampler::partner_index(std::uint64_t epoch, std::uint64_t index) const {
  toda::augment::SampleRng rng(
      toda::augment::sample_seed(options_.seed, epoch, index, toda::augment::SeedPurpose::kPointMixUp) ^
      kAdvMixPartnerSalt);
  return static_cast<std::size_t>(toda::augment::uniform_index(rng, static_cast<std::int64_t>(labelled_->size())));
}

toda::augment::SampleInputs AdvMixSampler::inputs(std::uint64_t epoch, std::uint64_t index) const {
  if (index >= size()) {
    throw std::out_of_range("AdvMix sample index " + std::to_string(index) + " >= size " + std::to_string(size()));
  }
  toda::augment::SampleInputs in;
  const std::size_t partner = partner_index(epoch, index);
  if (primary_is_labelled(epoch, index)) {
    // A labelled scan in place of the pseudo-labelled one: the partner's
    // neighbour, so it is not the partner itself when there are two or more.
    const std::size_t j = (partner + 1) % labelled_->size();
    in.primary = toda::augment::make_sample((*labelled_)[j], toda::augment::Origin::kTarget);
  } else {
    const toda::data::Frame& scan = (*unlabelled_)[index];
    toda::augment::PseudoLabelRecord record = artifact_->read_for(scan);
    toda::data::Frame frame = toda::data::frame_header(scan);
    frame.points = scan.points;
    frame.boxes = std::move(record.boxes);
    in.primary = toda::augment::make_sample(std::move(frame), toda::augment::Origin::kTarget,
                                            toda::augment::FrameLabels::kPseudo, std::move(record.gradient));
  }
  in.partner = toda::augment::make_sample((*labelled_)[partner], toda::augment::Origin::kTarget);
  return in;
}

toda::data::Frame AdvMixSampler::run_view(const toda::augment::AugmentPipeline& pipeline, std::uint64_t epoch,
                                          std::uint64_t index) const {
  return redraw_until_nonempty("AdvMix", pipeline.config().origin, epoch, index, size(), [&](std::uint64_t draw) {
    const toda::augment::SampleKey key{options_.seed, epoch, draw};
    toda::augment::PipelineResult result = pipeline.run(inputs(epoch, index), key);
    Eigen::Matrix4d forward = Eigen::Matrix4d::Identity();
    for (const auto& t : result.trace) {
      if (t.slot == InputSlot::kPrimary && t.transform) forward = similarity_of(*t.transform) * forward;
    }
    toda::data::Frame frame = std::move(result.sample.frame);
    frame.pose.matrix() = forward.inverse();
    return frame;
  });
}

toda::data::Frame AdvMixSampler::sample(std::uint64_t epoch, std::uint64_t index) const {
  return run_view(*am_, epoch, index);
}

SampleViews AdvMixSampler::sample_views(std::uint64_t epoch, std::uint64_t index) const {
  SampleViews views{run_view(*am_, epoch, index), std::nullopt};
  if (options_.two_views) views.second_view = run_view(*pm_, epoch, index);
  return views;
}

}  // namespace toda::stages
