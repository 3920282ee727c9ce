#include "worker/stages/experiment_runner.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <tuple>

#include "augment/data/dataset.h"
#include "augment/data/dataset_registry.h"
#include "augment/data/kitti_dataset.h"
#include "worker/stages/frame_dataset.h"
#include "augment/pseudo_label_artifact.h"
#include "experiment_test_support.h"
#include "model/checkpoint.h"

namespace toda::stages {
namespace {

using toda::data::Frame;
using namespace toda::stages::testing;

FrameList street_list(int n, std::uint64_t seed, const std::string& prefix) {
  auto list = std::make_shared<std::vector<Frame>>();
  for (int i = 0; i < n; ++i) list->push_back(tiny_street(seed + static_cast<std::uint64_t>(i), prefix + std::to_string(i)));
  return list;
}

class ExperimentRunner : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string text =
        "name: runner_test\n"
        "model: " + source_path("configs/models/centerpoint_pillar_tiny.yaml") + "\n"
        "data:\n"
        "  source: {format: waymo, root: unused, split: train}\n"
        "  target_train: {format: nuscenes, root: unused, split: all}\n"
        "  target_val: {format: nuscenes, root: unused, split: all}\n"
        "labels: {fraction: 0.3}\n"
        "stage1: {variant: mix, pipeline: " + source_path("configs/augment/stage1_targetmix.yaml") +
        ", ldm: false, p_mix: 0.5, epochs: 1, batch_size: 2}\n"
        "stage2: {am_pipeline: " + source_path("configs/augment/stage2_advmix.yaml") +
        ", pm_pipeline: " + source_path("configs/augment/stage2_pointmix.yaml") + ", epochs: 1, batch_size: 2}\n"
        "loader_threads: 0\n"
        "output_dir: " + dir.path + "/out\n";
    config = parse_experiment_config_text(text, "runner_test.yaml", dir.path);
    data.source = street_list(4, 1, "s");
    data.target_labelled = street_list(2, 20, "l");
    auto unlabelled = std::make_shared<std::vector<Frame>>(*street_list(4, 40, "u"));
    for (auto& f : *unlabelled) f.boxes.clear();
    data.target_unlabelled = unlabelled;
    data.target_val = *street_list(3, 60, "v");
  }

  ScratchFolder dir{"experiment_runner"};
  ExperimentConfig config;
  ExperimentData data;
};

TEST_F(ExperimentRunner, StagesChainThroughTheirFiles) {
  StageRuntime runtime;
  runtime.progress = ProgressStyle::kNone;
  int steps = 0;
  runtime.on_step = [&](const StepProgress&) { ++steps; };
  const TrainedStage teacher = run_targetmix_stage(config, data, dir.path + "/t/checkpoints", runtime);
  EXPECT_TRUE(std::filesystem::exists(teacher.checkpoint));
  EXPECT_EQ(teacher.summary.steps_done, 3);  // (4 source + 2 labelled) / batch 2, one epoch
  EXPECT_EQ(steps, 3);
  EXPECT_EQ(toda::model::read_checkpoint_info(teacher.checkpoint).config_name, "centerpoint_pillar_tiny");

  const std::string artifact = dir.path + "/pl/pseudo_labels.todapl";
  const PseudoLabelSummary pl = run_pseudo_label_stage(config, data, teacher.checkpoint, artifact);
  EXPECT_EQ(pl.frames, 4u);
  toda::augment::PseudoLabelArtifactReader reader(artifact);
  EXPECT_EQ(reader.frame_ids().size(), 4u);
  // Each stage's profile: the trainer's phases (collate, forward, backward,
  // optimizer all ran) and the pseudo-label pass's parts, adding up.
  const StageProfile& tp = teacher.summary.profile;
  EXPECT_EQ(tp.steps, 3);
  EXPECT_EQ(tp.samples, 6);
  for (const char* phase : {"collate", "host_to_device", "forward", "backward", "optimizer", "checkpoint"})
    EXPECT_GT(tp.phase(phase), 0.0) << phase;
  const StageProfile pp = pseudo_label_profile(pl, config.device);
  EXPECT_EQ(pp.stage, "pseudo_label");
  EXPECT_EQ(pp.samples, 4);
  EXPECT_GT(pp.phase("predict"), 0.0);
  EXPECT_GT(pp.phase("adversarial_gradient"), 0.0);
  EXPECT_LE(pl.predict_seconds + pl.gradient_seconds + pl.write_seconds, pl.wall_seconds);
  EXPECT_NEAR(pp.samples_per_second, 4 / pl.wall_seconds, 1e-9);
  ASSERT_TRUE(read_pseudo_label_summary(artifact));
  EXPECT_DOUBLE_EQ(read_pseudo_label_summary(artifact)->gradient_seconds, pl.gradient_seconds);
  // The pseudo-labels' quality needs the unlabelled scans' hidden boxes;
  // with them it scores the artifact's boxes (which the stage-2 samples
  // read) and leaves the unlabelled scans without boxes.
  EXPECT_FALSE(report_pseudo_label_quality(config, data, artifact));
  ExperimentData with_truth = data;
  auto truth = std::make_shared<std::vector<std::vector<toda::data::Box3D>>>();
  const FrameList unlabelled_with_boxes = street_list(4, 40, "u");  // as SetUp made them, boxes kept
  for (const Frame& f : *unlabelled_with_boxes) truth->push_back(f.boxes);
  with_truth.target_unlabelled_truth = truth;
  const std::optional<PseudoLabelQuality> quality = report_pseudo_label_quality(config, with_truth, artifact);
  ASSERT_TRUE(quality);
  EXPECT_EQ(quality->frames, 4u);
  EXPECT_GT(quality->truth_boxes, 0u);
  EXPECT_TRUE(quality->mean_ap >= 0 && quality->mean_ap <= 1);
  for (const Frame& f : *data.target_unlabelled) EXPECT_TRUE(f.boxes.empty());
  with_truth.target_unlabelled_truth = std::make_shared<std::vector<std::vector<toda::data::Box3D>>>(4);
  EXPECT_FALSE(report_pseudo_label_quality(config, with_truth, artifact));  // the dataset has no boxes for them
  with_truth.target_unlabelled_truth = truth;
  EXPECT_FALSE(report_pseudo_label_quality(config, with_truth, dir.path + "/missing.todapl"));  // a warning only

  const TrainedStage student = run_advmix_stage(config, data, teacher.checkpoint, artifact, dir.path + "/s/checkpoints", runtime);
  EXPECT_TRUE(std::filesystem::exists(student.checkpoint));
  EXPECT_EQ(student.summary.steps_done, 2);  // 4 unlabelled / batch 2
  ASSERT_TRUE(student.summary.last_loss);
  EXPECT_TRUE(std::isfinite(student.summary.last_loss->part("cons")));
  EXPECT_EQ(student.summary.profile.stage, "advmix");
  EXPECT_GT(student.summary.profile.phase("backward"), 0.0);

  const std::string metrics = dir.path + "/eval/metrics.json";
  const DetectionEvaluation e = run_evaluation_stage(config, data, student.checkpoint, metrics);
  EXPECT_EQ(e.num_frames, 3u);
  EXPECT_TRUE(std::isfinite(e.mean_ap) && e.mean_ap >= 0 && e.mean_ap <= 1);
  EXPECT_TRUE(std::isfinite(e.nd_score));
  EXPECT_TRUE(std::filesystem::exists(metrics));
}

TEST_F(ExperimentRunner, StudentStartsFromTheTeacher) {
  StageRuntime runtime;
  runtime.progress = ProgressStyle::kNone;
  const TrainedStage teacher = run_targetmix_stage(config, data, dir.path + "/t/checkpoints", runtime);
  auto a = load_detector(config, teacher.checkpoint);
  auto b = load_detector(config, teacher.checkpoint);
  const auto pa = a->parameters(), pb = b->parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (std::size_t i = 0; i < pa.size(); ++i) EXPECT_TRUE(pa[i].equal(pb[i]));
  EXPECT_THROW(load_detector(config, dir.path + "/missing.pt"), toda::data::DatasetError);
}

TEST_F(ExperimentRunner, RejectsMissingInputs) {
  ExperimentData no_unlabelled = data;
  no_unlabelled.target_unlabelled = std::make_shared<std::vector<Frame>>();
  EXPECT_THROW(run_pseudo_label_stage(config, no_unlabelled, "x.pt", dir.path + "/a.todapl"), std::invalid_argument);
  EXPECT_THROW(run_pseudo_label_stage(config, data, dir.path + "/missing.pt", dir.path + "/a.todapl"),
               toda::data::DatasetError);
  ExperimentData no_val = data;
  no_val.target_val.clear();
  EXPECT_THROW(run_evaluation_stage(config, no_val, "x.pt"), std::invalid_argument);
  ExperimentData no_source = data;
  no_source.source.reset();
  EXPECT_THROW(run_targetmix_stage(config, no_source, dir.path + "/c"), std::invalid_argument);
}

TEST_F(ExperimentRunner, StagePiecesForOtherCallers) {
  const auto source = make_targetmix_source(config, data);
  EXPECT_EQ(source->size(), 6u);  // N_s + N_tl
  EXPECT_DOUBLE_EQ(source->mix_probability(), 0.5);
  EXPECT_EQ(make_stage_objective(config, ExperimentStage::kTargetMix)->name(), "supervised");
  const auto advmix = make_stage_objective(config, ExperimentStage::kAdvMix);
  EXPECT_EQ(advmix->name(), "advmix");
  EXPECT_TRUE(advmix->needs_second_views());
  EXPECT_THROW(make_stage_objective(config, ExperimentStage::kEvaluate), std::invalid_argument);
  StageRuntime runtime;
  const TrainerOptions o = stage_trainer_options(config, ExperimentStage::kAdvMix, dir.path + "/c", runtime, 100);
  EXPECT_EQ(o.stage, "advmix");
  EXPECT_EQ(o.batch_size, 2);
  EXPECT_EQ(o.epochs, 1);
  EXPECT_EQ(o.log_path, dir.path + "/train.jsonl");
  EXPECT_EQ(o.loader_threads, config.loader_threads);
  runtime.loader_threads = 3;
  EXPECT_EQ(stage_trainer_options(config, ExperimentStage::kAdvMix, dir.path + "/c", runtime, 100).loader_threads, 3);
  EXPECT_EQ(stage_trainer_options(config, ExperimentStage::kTargetMix, dir.path + "/c", runtime, 1).batch_size, 1);
  runtime.world_size = 2;
  EXPECT_THROW(stage_trainer_options(config, ExperimentStage::kTargetMix, dir.path + "/c", runtime, 1),
               std::invalid_argument);
  EXPECT_THROW(stage_trainer_options(config, ExperimentStage::kPseudoLabel, dir.path + "/c", {}, 10),
               std::invalid_argument);
  EXPECT_THROW(make_advmix_source(config, data, dir.path + "/missing.todapl"), toda::data::DatasetError);
}

// The service's trainer brings its own samples and a prepare step; the
// stage must train exactly as when it builds the same samples itself.
TEST_F(ExperimentRunner, OutsideSamplesTrainLikeTheBuiltOnes) {
  StageRuntime runtime;
  runtime.progress = ProgressStyle::kNone;
  const TrainedStage built = run_targetmix_stage(config, data, dir.path + "/built/checkpoints", runtime);

  const std::unique_ptr<TargetMixSampler> samples = make_targetmix_source(config, data);
  StageRuntime outside = runtime;
  outside.samples = samples.get();
  outside.loader_threads = 0;
  int prepared = 0;
  std::vector<at::Tensor> initial;
  outside.prepare = [&](toda::model::CenterPointImpl& model) {
    ++prepared;
    for (const auto& p : model.parameters()) initial.push_back(p.detach().clone());
  };
  const ExperimentData none;  // nothing to read: the samples come built
  const TrainedStage streamed = run_targetmix_stage(config, none, dir.path + "/outside/checkpoints", outside);
  EXPECT_EQ(prepared, 1);
  EXPECT_EQ(streamed.summary.steps_done, built.summary.steps_done);

  auto a = load_detector(config, built.checkpoint);
  auto b = load_detector(config, streamed.checkpoint);
  const auto pa = a->parameters(), pb = b->parameters();
  ASSERT_EQ(pa.size(), pb.size());
  ASSERT_EQ(initial.size(), pb.size());
  bool trained = false;
  for (std::size_t i = 0; i < pa.size(); ++i) {
    EXPECT_TRUE(pa[i].equal(pb[i])) << "parameter " << i;
    trained = trained || !initial[i].equal(pb[i]);
  }
  EXPECT_TRUE(trained);  // prepare saw the model before the first step

  // Stage 2 with outside samples reads no artifact; it still needs a teacher.
  const std::string artifact = dir.path + "/pl/pseudo_labels.todapl";
  run_pseudo_label_stage(config, data, built.checkpoint, artifact);
  const std::unique_ptr<SampleSource> views = make_advmix_source(config, data, artifact);
  outside.samples = views.get();
  prepared = 0;
  initial.clear();
  const TrainedStage student = run_advmix_stage(config, none, built.checkpoint, "", dir.path + "/s/checkpoints", outside);
  EXPECT_EQ(prepared, 1);
  EXPECT_EQ(student.summary.steps_done, 2);
  ASSERT_EQ(initial.size(), pa.size());
  for (std::size_t i = 0; i < pa.size(); ++i) EXPECT_TRUE(initial[i].equal(pa[i])) << "student starts as the teacher";
  EXPECT_THROW(run_advmix_stage(config, none, "", "", dir.path + "/s2/checkpoints", outside), std::invalid_argument);
}

// Loading on several threads gives the frames of one thread, in order, and
// the same error: the first bad frame in the split's order.
TEST(LoadFrames, ThreadsChangeNeitherTheFramesNorTheError) {
  ScratchFolder dir{"load_frames"};
  {
    toda::data::KittiWriter writer(dir.path, "train");
    for (int i = 0; i < 9; ++i) {
      char id[8];
      std::snprintf(id, sizeof id, "%06d", i);
      writer.write(tiny_street(200 + static_cast<std::uint64_t>(i), id));
    }
    writer.finish();
  }
  toda::data::DatasetLocation location;
  location.kind = toda::data::DatasetKind::kKitti;
  location.root = dir.path;
  location.split = "train";
  FramePreprocessing prep;
  prep.crop_to_range = false;
  const std::vector<Frame> one = load_frames(location, prep, 0, 1);
  const std::vector<Frame> four = load_frames(location, prep, 0, 4);
  ASSERT_EQ(one.size(), 9u);
  ASSERT_EQ(four.size(), 9u);
  for (std::size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i].frame_id, four[i].frame_id);
    EXPECT_TRUE(one[i].points.xyzi.isApprox(four[i].points.xyzi, 0.0f)) << i;
    EXPECT_EQ(one[i].boxes.size(), four[i].boxes.size());
  }
  EXPECT_EQ(load_frames(location, prep, 4, 3).size(), 4u);
  // Frames 3 and 6 truncated mid-point: both thread counts name frame 3.
  for (const int bad : {6, 3}) {
    char name[32];
    std::snprintf(name, sizeof name, "/training/velodyne/%06d.bin", bad);
    std::filesystem::resize_file(dir.path + name, 10);
  }
  for (const int threads : {1, 4}) {
    try {
      load_frames(location, prep, 0, threads);
      ADD_FAILURE() << "a truncated frame was loaded";
    } catch (const toda::data::DatasetError& e) {
      EXPECT_NE(std::string(e.what()).find("frame 3 ('000003')"), std::string::npos) << threads << ": " << e.what();
    }
  }
}

TEST(StageTrainingSettings, PicksTheStageAndFitsTheBatch) {
  ExperimentConfig config;
  config.stage1.training.batch_size = 6;
  EXPECT_EQ(&stage_training_settings(config, ExperimentStage::kTargetMix), &config.stage1.training);
  EXPECT_THROW(stage_training_settings(config, ExperimentStage::kAdvMix), std::invalid_argument);  // no stage2
  EXPECT_THROW(stage_training_settings(config, ExperimentStage::kEvaluate), std::invalid_argument);
  config.stage2.emplace();
  EXPECT_EQ(&stage_training_settings(config, ExperimentStage::kAdvMix), &config.stage2->training);

  EXPECT_EQ(fitted_global_batch(4, 13, 2), 4);
  EXPECT_EQ(fitted_global_batch(4, 4, 2), 4);
  EXPECT_EQ(fitted_global_batch(8, 5, 2), 4);  // 5 samples, 2 ranks: batches of 4
  EXPECT_EQ(fitted_global_batch(8, 5, 1), 5);
  EXPECT_THROW(fitted_global_batch(8, 1, 2), std::invalid_argument);
  EXPECT_THROW(fitted_global_batch(0, 10, 1), std::invalid_argument);
  EXPECT_THROW(fitted_global_batch(4, 10, 0), std::invalid_argument);
}

TEST(ExperimentDataNeeds, FollowTheStages) {
  const std::string base = source_path("configs/experiments/");
  const auto so = data_needs(load_experiment_config(base + "source_only.yaml"));
  EXPECT_TRUE(so.source);
  EXPECT_FALSE(so.target_train);
  EXPECT_TRUE(so.target_val);
  const auto to = data_needs(load_experiment_config(base + "target_only.yaml"));
  EXPECT_FALSE(to.source);
  EXPECT_TRUE(to.target_train);
  const auto adv = data_needs(load_experiment_config(base + "adv.yaml"));  // reuses a teacher
  EXPECT_FALSE(adv.source);
  EXPECT_TRUE(adv.target_train);
}

TEST(ExperimentDataNeeds, OfEachStagesSampleSource) {
  ExperimentConfig config;
  for (const auto& [variant, source, target] :
       {std::tuple{Stage1Variant::kMix, true, true}, std::tuple{Stage1Variant::kSourceOnly, true, false},
        std::tuple{Stage1Variant::kTargetOnly, false, true}}) {
    config.stage1.variant = variant;
    const DataNeeds n = sample_source_data_needs(config, ExperimentStage::kTargetMix);
    EXPECT_EQ(n.source, source) << to_string(variant);
    EXPECT_EQ(n.target_train, target) << to_string(variant);
    EXPECT_FALSE(n.target_val);
  }
  const DataNeeds s2 = sample_source_data_needs(config, ExperimentStage::kAdvMix);
  EXPECT_TRUE(!s2.source && s2.target_train && !s2.target_val);
  for (ExperimentStage stage : {ExperimentStage::kPseudoLabel, ExperimentStage::kEvaluate}) {
    const DataNeeds n = sample_source_data_needs(config, stage);
    EXPECT_TRUE(!n.source && !n.target_train && !n.target_val) << to_string(stage);
  }
}

TEST(ResultsTable, RoundTripAndClosedGap) {
  ResultRow so, oracle, toda;
  so.name = "source_only";
  so.ap = 0.4;
  so.nds = 0.5;
  oracle.name = "oracle";
  oracle.ap = 0.8;
  oracle.nds = 0.7;
  toda.name = "toda";
  toda.label_fraction = 0.01;
  toda.ap = 0.7;
  toda.nds = 0.55;
  toda.kitti_ap = std::nan("");
  toda.stage_seconds = {{"targetmix", 12.5}};
  StageProfile profile;
  profile.stage = "targetmix";
  profile.wall_seconds = 12.4;
  profile.phase_seconds = {{"data_wait", 1.0}, {"forward", 6.0}, {"other", 5.4}};
  profile.samples = 64;
  toda.profiles = {profile};
  toda.pseudo_boxes_per_frame = 3.25;
  set_closed_gaps(toda, so, oracle);
  ASSERT_TRUE(toda.closed_gap_ap && toda.closed_gap_nds);
  EXPECT_NEAR(*toda.closed_gap_ap, 0.75, 1e-12);  // (0.7 - 0.4) / (0.8 - 0.4)
  EXPECT_NEAR(*toda.closed_gap_nds, 0.25, 1e-12);
  ResultRow worse_oracle = oracle;
  worse_oracle.nds = 0.4;  // below source-only: no gap defined
  ResultRow r = toda;
  set_closed_gaps(r, so, worse_oracle);
  EXPECT_FALSE(r.closed_gap_nds);
  EXPECT_TRUE(r.closed_gap_ap);

  const ResultRow back = row_from_json(nlohmann::json::parse(to_json(toda).dump()), "<t>");
  EXPECT_EQ(back.name, "toda");
  EXPECT_DOUBLE_EQ(back.ap, 0.7);
  EXPECT_TRUE(std::isnan(back.kitti_ap));
  ASSERT_EQ(back.profiles.size(), 1u);
  EXPECT_EQ(back.profiles[0].phase_seconds, profile.phase_seconds);  // the order too
  EXPECT_EQ(back.profiles[0].samples, 64);
  EXPECT_DOUBLE_EQ(*back.closed_gap_ap, *toda.closed_gap_ap);
  ASSERT_EQ(back.stage_seconds.size(), 1u);
  EXPECT_DOUBLE_EQ(back.stage_seconds[0].seconds, 12.5);
  EXPECT_DOUBLE_EQ(*back.pseudo_boxes_per_frame, 3.25);
  EXPECT_FALSE(row_from_json(nlohmann::json::parse(to_json(so).dump()), "<t>").pseudo_boxes_per_frame);

  const std::string table = format_results_table({so, oracle, toda});
  EXPECT_NE(table.find("| toda | 1% | 70.0 | 55.0 | - | 75.0% | 25.0% | 3.25 |"), std::string::npos) << table;
  EXPECT_NE(table.find("| source_only | 0.0% | 40.0 | 50.0 | 0.0 | - | - | - |"), std::string::npos) << table;
  EXPECT_THROW(row_from_json(nlohmann::json::parse("{\"name\": \"x\"}"), "<t>"), toda::data::DatasetError);
  EXPECT_THROW(row_from_json(nlohmann::json::parse("[1]"), "<t>"), toda::data::DatasetError);
  EXPECT_THROW(load_result_row("/nonexistent/results.json"), toda::data::DatasetError);
  // No row measured its pseudo-labels: no column for them.
  EXPECT_EQ(table.find("pseudo-labels AP"), std::string::npos) << table;

  // The pseudo-labels' quality: round trip, and a column once a row has it.
  PseudoLabelQuality q;
  q.frames = 1980;
  q.kept_boxes = 28000;
  q.truth_boxes = 19000;
  q.mean_ap = 0.625;
  q.recall = 0.81;
  q.precision = 0.5;
  toda.pseudo_label_quality = q;
  const ResultRow measured = row_from_json(nlohmann::json::parse(to_json(toda).dump()), "<t>");
  ASSERT_TRUE(measured.pseudo_label_quality);
  EXPECT_EQ(measured.pseudo_label_quality->frames, 1980u);
  EXPECT_EQ(measured.pseudo_label_quality->kept_boxes, 28000u);
  EXPECT_EQ(measured.pseudo_label_quality->truth_boxes, 19000u);
  EXPECT_DOUBLE_EQ(measured.pseudo_label_quality->mean_ap, 0.625);
  EXPECT_DOUBLE_EQ(measured.pseudo_label_quality->recall, 0.81);
  EXPECT_DOUBLE_EQ(measured.pseudo_label_quality->precision, 0.5);
  EXPECT_FALSE(row_from_json(nlohmann::json::parse(to_json(so).dump()), "<t>").pseudo_label_quality);
  const std::string with_quality = format_results_table({so, toda});
  EXPECT_NE(with_quality.find("| 3.25 | 62.5 / 81.0 / 50.0 |"), std::string::npos) << with_quality;
  EXPECT_NE(with_quality.find("| 0.0% | 40.0 | 50.0 | 0.0 | - | - | - | - |"), std::string::npos) << with_quality;
  nlohmann::json bad = to_json(toda);
  bad["pseudo_label_quality"]["mean_ap"] = "high";
  EXPECT_THROW(row_from_json(bad, "<t>"), toda::data::DatasetError);
}

}  // namespace
}  // namespace toda::stages
