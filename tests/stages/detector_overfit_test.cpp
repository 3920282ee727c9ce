// The detector learns: trained on 4 synthetic nuScenes-like scans
// (augment/data/synth, generated in-process) with the tiny CPU config and the
// shared training loop, it detects the cars of those very scans with
// nuScenes-style car AP (mean over 0.5 / 1 / 2 / 4 m, toda_eval's devkit
// metrics) of at least 0.9.
#include <ATen/Parallel.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "augment/data/synth/frame_synthesizer.h"
#include "augment/data/synth/synth_config.h"
#include "model/detector_config.h"
#include "worker/stages/detector_evaluation.h"
#include "worker/stages/detector_trainer.h"
#include "worker/stages/frame_dataset.h"
#include "worker/stages/supervised_objective.h"

namespace toda::stages {
namespace {

constexpr int kEpochs = 20;

TEST(DetectorOverfit, ReachesCarApAboveNinetyPercentOnFourScans) {
  at::set_num_threads(2);
  const std::string root = TODA_SOURCE_DIR;
  model::DetectorConfig config = model::load_detector_config(root + "/configs/models/centerpoint_pillar_tiny.yaml");
  // OpenPCDet's BN momentum 0.01 moves the running statistics only ~45 % of
  // the way in 60 steps; eval mode would then normalise with stale ones.
  // The overfit variant uses 0.1 (as the tiny head already does).
  config.encoder.bn_momentum = 0.1;
  config.backbone.bn_momentum = 0.1;
  const data::synth::SynthConfig synth =
      data::synth::load_synth_config(root + "/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml");
  data::synth::FrameSynthesizer synthesizer(synth.domain("target"));
  FramePreprocessing prep = preprocessing_for(config);
  prep.min_box_points = 1;
  std::vector<data::Frame> frames;
  std::size_t cars = 0;
  for (int scene = 0; scene < 4; ++scene) {
    // One frame of each of 4 scenes (a scene lasts sequence_length frames).
    data::Frame f = synthesizer.generate("train", scene * synth.domain("target").sequence_length);
    preprocess_frame(f, prep);
    cars += f.boxes.size();
    frames.push_back(std::move(f));
  }
  ASSERT_GE(cars, 8u) << "the scenes should hold cars";

  at::manual_seed(0);
  model::CenterPoint model(config);
  FrameListSource source(frames);
  SupervisedObjective objective;
  TrainerOptions options;
  options.stage = "overfit";
  options.epochs = kEpochs;
  options.batch_size = 2;
  options.progress = ProgressStyle::kLines;
  options.progress_every_steps = 20;
  const TrainingSummary summary = train_detector(*model, source, objective, options);
  ASSERT_TRUE(summary.last_loss.has_value());

  const DetectionEvaluation eval = evaluate_detector(*model, frames);
  std::fprintf(stderr, "%s", eval.format().c_str());
  const ClassEvaluation& car = eval.at("car");
  EXPECT_EQ(car.num_ground_truth, cars);
  EXPECT_GE(car.mean_distance_ap, 0.9);
  EXPECT_GE(car.ap_by_distance.back(), 0.9);  // 4 m
}

}  // namespace
}  // namespace toda::stages
