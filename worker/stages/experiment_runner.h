// One TODA experiment, stage by stage: stage 1 (TargetMix or a baseline)
// trains the teacher, the pseudo-labelling pass labels the unlabelled target
// scans, stage 2 (AdvMix) trains the student from the teacher, and the
// evaluation scores the final model on the target validation set.
//
// Each stage is an entry point with explicit inputs and outputs (checkpoint
// and artifact paths), so `toda run` (run_experiment) and the service's
// trainer workers call the same functions with their own paths, rank and
// world size. Datasets come from load_experiment_data, which also makes or
// loads the seeded label split file (augment/label_split.h) so that every
// run and worker of an experiment sees the same labelled frames.
//
// Layout under output_dir (run_experiment):
//   targetmix/checkpoints/{step_*.pt,latest.pt}  targetmix/train.jsonl
//   pseudo_label/pseudo_labels.todapl
//   advmix/checkpoints/...  advmix/train.jsonl
//   evaluate/metrics.json   results.json
// A stage whose output is complete (its `done` marker) is skipped when the
// experiment runs again; a stage interrupted mid-way resumes from its latest
// checkpoint (the trainer's exact resume).
//
// Errors: bad config values, missing inputs (a teacher checkpoint, the
// artifact), data that cannot be read, or a label fraction that leaves no
// unlabelled frames for stage 2 throw (std::invalid_argument or
// toda::data::DatasetError) naming the stage and what failed.
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "augment/label_split.h"
#include "worker/stages/detector_evaluation.h"
#include "worker/stages/detector_trainer.h"
#include "worker/stages/experiment_config.h"
#include "worker/stages/pseudo_labelling.h"
#include "worker/stages/results_table.h"
#include "worker/stages/targetmix_sampler.h"

namespace toda::stages {

// What each stage reads. Lists a stage does not need may stay empty.
struct ExperimentData {
  FrameList source;               // labelled source scans (stage 1), intensities raw (the pipeline normalises)
  FrameList target_labelled;      // labelled target scans, preprocessed
  FrameList target_unlabelled;    // the rest of target_train, preprocessed, without their boxes
  // The boxes the dataset has for target_unlabelled[i] (empty lists when it
  // has none): read only to report the pseudo-labels' quality
  // (pseudo_label_quality.h), never by a sample source or a loss.
  std::shared_ptr<const std::vector<std::vector<toda::data::Box3D>>> target_unlabelled_truth;
  std::vector<toda::data::Frame> target_val;
  toda::augment::LabelSplit split;
};

struct DataNeeds {
  bool source = true;
  bool target_train = true;
  bool target_val = true;
};
// The data the experiment's stages need.
DataNeeds data_needs(const ExperimentConfig& config);
// The data the sample source of one training stage reads (make_*_source):
// stage 1 the source and/or labelled target scans by variant, stage 2 the
// target train split; nothing for the other stages.
DataNeeds sample_source_data_needs(const ExperimentConfig& config, ExperimentStage stage);

ExperimentData load_experiment_data(const ExperimentConfig& config, const DataNeeds& needs);

// How a stage runs in this process (a trainer worker sets rank/world_size,
// its gradient all-reduce hook, the samples it streams and its prepare step).
struct StageRuntime {
  int rank = 0;
  int world_size = 1;
  StepHooks hooks;
  ProgressStyle progress = ProgressStyle::kAuto;
  bool resume = true;
  ProgressCallback on_step;  // in addition to the progress display
  // When set, the training stages train on these samples instead of the
  // source they would build from the data (whose lists may then stay empty);
  // not owned, must outlive the call.
  const SampleSource* samples = nullptr;
  // Runs on the stage's model once it is built (or loaded) and on its
  // device, before training starts.
  std::function<void(toda::model::CenterPointImpl&)> prepare;
  // Overrides config.loader_threads (samples that arrive built need none).
  std::optional<int> loader_threads;
  // See TrainerOptions::checkpoint_acknowledged.
  std::function<bool(const std::string& checkpoint_path)> checkpoint_acknowledged;
};

struct TrainedStage {
  std::string checkpoint;  // the final checkpoint
  TrainingSummary summary;
};

// Stage 1 into checkpoint_dir (log beside it: <checkpoint_dir>/../train.jsonl).
// With runtime.samples set, data is not read (the training stages below alike).
TrainedStage run_targetmix_stage(const ExperimentConfig& config, const ExperimentData& data,
                                 const std::string& checkpoint_dir, const StageRuntime& runtime = {});

// The teacher at teacher_checkpoint labels data.target_unlabelled into the
// artifact at artifact_path.
PseudoLabelSummary run_pseudo_label_stage(const ExperimentConfig& config, const ExperimentData& data,
                                          const std::string& teacher_checkpoint, const std::string& artifact_path);
// The pseudo-label pass as a stage profile (predict, adversarial_gradient,
// write, other; frames as samples), with the GPU memory high-water mark of
// `device` ("cpu", "cuda", ...).
StageProfile pseudo_label_profile(const PseudoLabelSummary& summary, const std::string& device);
// The artifact's boxes scored against data.target_unlabelled_truth
// (pseudo_label_quality.h), logged; std::nullopt when the dataset has no
// boxes for the unlabelled scans or the artifact cannot be scored (a
// warning: a report never fails the experiment).
std::optional<PseudoLabelQuality> report_pseudo_label_quality(const ExperimentConfig& config,
                                                              const ExperimentData& data,
                                                              const std::string& artifact_path);

// Stage 2: the student starts from teacher_checkpoint; artifact_path is only
// read when the samples are built here (runtime.samples unset).
TrainedStage run_advmix_stage(const ExperimentConfig& config, const ExperimentData& data,
                              const std::string& teacher_checkpoint, const std::string& artifact_path,
                              const std::string& checkpoint_dir, const StageRuntime& runtime = {});

// Scores the checkpoint on data.target_val; writes metrics_path when set.
DetectionEvaluation run_evaluation_stage(const ExperimentConfig& config, const ExperimentData& data,
                                         const std::string& checkpoint, const std::string& metrics_path = "");

// The pieces the stages are built from, for callers that drive the training
// loop themselves (the service's trainer and augmentation workers), so that
// they train on the same samples, with the same objective and schedule, as
// run_*_stage:
//  - the stage-1 sample source (config.stage1 on data.source and
//    data.target_labelled) and the stage-2 one (the two views over
//    data.target_unlabelled with the artifact's pseudo-labels);
std::unique_ptr<TargetMixSampler> make_targetmix_source(const ExperimentConfig& config, const ExperimentData& data);
std::unique_ptr<SampleSource> make_advmix_source(const ExperimentConfig& config, const ExperimentData& data,
                                                 const std::string& artifact_path);
//  - the objective of a training stage (kTargetMix: L_det; kAdvMix: the
//    AdvMix loss); std::invalid_argument for other stages;
std::unique_ptr<TrainingObjective> make_stage_objective(const ExperimentConfig& config, ExperimentStage stage);
//  - the training settings of a training stage (config.stage1.training or
//    config.stage2->training); std::invalid_argument for other stages;
const StageTraining& stage_training_settings(const ExperimentConfig& config, ExperimentStage stage);
//  - the global batch of one step: batch_size, or for a dataset smaller
//    than one batch the largest multiple of world_size that fits (one step
//    per epoch rather than none); std::invalid_argument when no multiple
//    fits or batch_size / world_size < 1;
int fitted_global_batch(int batch_size, std::size_t dataset_size, int world_size);
//  - the trainer options of a training stage (epochs, the fitted global
//    batch, seed, device, LR override, log beside checkpoint_dir).
TrainerOptions stage_trainer_options(const ExperimentConfig& config, ExperimentStage stage,
                                     const std::string& checkpoint_dir, const StageRuntime& runtime,
                                     std::size_t dataset_size);

// The whole experiment in this process, into config.output_dir; writes and
// returns results.json's row (closed gaps from config.compare_* when they
// exist).
ResultRow run_experiment(const ExperimentConfig& config, const StageRuntime& runtime = {});

// The detector of the config with the checkpoint's weights, on the device.
toda::model::CenterPoint load_detector(const ExperimentConfig& config, const std::string& checkpoint);

}  // namespace toda::stages
