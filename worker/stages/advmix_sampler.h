// The stage-2 sample source of TODA (AdvMix): two views of the same
// pseudo-labelled target scan per index, built from the pseudo-label
// artifact (boxes + the teacher's gradient) and the labelled target scans.
//
//   D_AM: configs/augment/stage2_advmix.yaml -- Adversarial Point
//         Augmentation on the pseudo-labelled scan, the global
//         augmentations, GT sampling into the labelled partner, Point-MixUp
//         with the partner (P_am);
//   D_PM: configs/augment/stage2_pointmix.yaml -- the same without the
//         adversarial op, with its own MixUp lambda.
// Both run with the same SampleKey, so they share the flips, rotation,
// scaling, GT samples and the decision to mix (augment_pipeline.h).
//
// Index i (N = unlabelled scans) takes unlabelled[i] with its pseudo-boxes
// (score >= keep threshold, as the artifact holds them) and gradient; the
// partner is labelled[j], j drawn from sample_seed(seed, epoch, i,
// kPointMixUp) ^ kAdvMixPartnerSalt. When MixUp does not apply to the
// sample (its gate says no, or mixup is off), the primary is instead a
// labelled scan with probability labelled_probability (0.3, the
// reference), which adversarial augmentation leaves untouched.
//
// Switches (Table VI and the SSDA3D baseline): adversarial off drops the
// adversarial op (D_AM is then clean); mixup off drops point_mixup from
// both views; two_views off serves D_AM alone (sample()).
//
// The common frame of the two views: each view's `pose` is set to the map
// from its augmented frame back to the scan's frame as loaded (the inverse
// of the global flips, rotation, scaling and translation its primary went
// through; a similarity, use pose.matrix()). advmix_objective.h maps each
// view's predicted boxes through it before L_cons matches them. Nothing
// else in training reads a training view's pose.
//
// Guarantees: sample_views(epoch, i) is a pure function of the
// construction arguments, epoch and i; thread-safe. A view left without
// points after the crop is rebuilt from the next key (up to 8 times), then
// std::runtime_error. The artifact record must match the scan
// (fingerprint; toda::data::DatasetError otherwise).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "augment/augment_pipeline.h"
#include "augment/pipeline_config.h"
#include "augment/pseudo_label_artifact.h"
#include "worker/stages/sample_source.h"
#include "worker/stages/targetmix_sampler.h"

namespace toda::stages {

constexpr std::uint64_t kAdvMixPartnerSalt = 0x414456504152544eULL;   // "ADVPARTN"
constexpr std::uint64_t kAdvMixLabelledSalt = 0x4144564c4142454cULL;  // "ADVLABEL"

struct AdvMixSamplerOptions {
  std::uint64_t seed = 0;
  bool adversarial = true;
  bool mixup = true;
  bool two_views = true;
  std::optional<double> p_am;       // overrides point_mixup's probability in both views
  double labelled_probability = 0.3;
};

class AdvMixSampler : public SampleSource {
 public:
  // `unlabelled`: the scans the artifact labels (as passed to the
  // pseudo-labelling pass); `labelled`: the labelled target scans (partners
  // and the GT-sampling database). Throws std::invalid_argument for empty
  // lists, a scan missing from the artifact, bad options or pipelines that
  // are not an AdvMix pair.
  AdvMixSampler(toda::augment::PipelineConfig am_view, toda::augment::PipelineConfig pm_view, FrameList unlabelled,
                FrameList labelled, std::shared_ptr<const toda::augment::PseudoLabelArtifactReader> artifact,
                AdvMixSamplerOptions options);

  std::size_t size() const override { return unlabelled_->size(); }
  // D_AM alone.
  toda::data::Frame sample(std::uint64_t epoch, std::uint64_t index) const override;
  // D_AM as `view`, D_PM as `second_view` (absent without two_views).
  SampleViews sample_views(std::uint64_t epoch, std::uint64_t index) const override;

  // Whether index i's primary is a labelled scan (see above).
  bool primary_is_labelled(std::uint64_t epoch, std::uint64_t index) const;
  // Whether index i's views are mixed with the partner.
  bool mixes(std::uint64_t epoch, std::uint64_t index) const;
  // The labelled partner of index i.
  std::size_t partner_index(std::uint64_t epoch, std::uint64_t index) const;

 private:
  toda::augment::SampleInputs inputs(std::uint64_t epoch, std::uint64_t index) const;
  toda::data::Frame run_view(const toda::augment::AugmentPipeline& pipeline, std::uint64_t epoch,
                             std::uint64_t index) const;

  AdvMixSamplerOptions options_;
  FrameList unlabelled_;
  FrameList labelled_;
  std::shared_ptr<const toda::augment::PseudoLabelArtifactReader> artifact_;
  std::unique_ptr<toda::augment::AugmentPipeline> am_;
  std::unique_ptr<toda::augment::AugmentPipeline> pm_;
  std::ptrdiff_t am_mixup_op_ = -1;  // index of point_mixup in am_'s config
  double p_am_ = 0;
};

}  // namespace toda::stages
