// The service's side of the experiment stages: how a trainer or augmentation
// worker turns its Assignment into calls of the stage logic
// (worker/stages/, the same code `toda run` uses).
//
// A thin adapter: the stage's sample source (the augmenter builds it), the
// training of a stage on the streamed samples (the trainer), the input
// artifacts an assignment names, and the results rows. The sources, the
// objectives, the trainer options (seeds, the one-cycle LR, the fitted batch
// for tiny datasets) and the stage training itself are experiment_runner's
// (make_*_source, run_*_stage with StageRuntime::samples/prepare), so a
// service run and `toda run` with the same config train on the same samples
// in the same order with the same code.
//
// Errors: a config the stage logic rejects, or an assignment without the
// input artifacts its stage needs, throw std::invalid_argument (not worth a
// retry); data or file problems throw toda::data::DatasetError.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "toda/v1/workers.pb.h"
#include "worker/stages/detector_trainer.h"
#include "worker/stages/experiment_config.h"
#include "worker/stages/experiment_runner.h"
#include "worker/stages/sample_source.h"
#include "worker/streamed_sample_source.h"

namespace toda::worker {

// The stage of an assignment; throws std::invalid_argument for UNSPECIFIED.
stages::ExperimentStage experiment_stage(v1::Stage stage);

// The assignment's effective config; relative paths (and `base:`) resolve
// against `config_root` (the folder the submitted file came from, the same
// path on every node).
stages::ExperimentConfig assignment_config(const v1::Assignment& assignment, const std::string& config_root);

// The input artifacts of an assignment, by what a stage reads.
struct StageInputs {
  std::string teacher_checkpoint;  // final checkpoint of TARGETMIX
  std::string student_checkpoint;  // final checkpoint of ADVMIX
  std::string pseudo_labels;       // the PSEUDO_LABELS artifact
  // The model EVALUATE scores: the student when there is one, else the teacher.
  std::string evaluated_checkpoint() const { return student_checkpoint.empty() ? teacher_checkpoint : student_checkpoint; }
};
StageInputs stage_inputs(const v1::Assignment& assignment, const std::string& artifact_root = "");

// What each role loads for a stage (trainers stream their training samples).
stages::DataNeeds augmenter_data_needs(const stages::ExperimentConfig& config, stages::ExperimentStage stage);
stages::DataNeeds trainer_data_needs(const stages::ExperimentConfig& config, stages::ExperimentStage stage, int rank);

// The training settings of a training stage (TARGETMIX or ADVMIX):
// stages::stage_training_settings.
const stages::StageTraining& stage_training(const stages::ExperimentConfig& config, stages::ExperimentStage stage);

// The augmenter's sample source of a training stage.
std::shared_ptr<const stages::SampleSource> stage_sample_source(const stages::ExperimentConfig& config,
                                                                const stages::ExperimentData& data,
                                                                stages::ExperimentStage stage,
                                                                const StageInputs& inputs);

// Whether the stage's samples have two views (AdvMix with consistency).
bool stage_has_two_views(const stages::ExperimentConfig& config, stages::ExperimentStage stage);

// Trains one rank of a training stage on `samples` into checkpoint_dir
// through run_targetmix_stage / run_advmix_stage (the teacher comes from
// inputs.teacher_checkpoint). `prepare(model)` runs after the model is built
// and moved to its device and before training (the trainer broadcasts rank
// 0's weights there and installs its gradient buckets); runtime.hooks /
// on_step are passed on.
stages::TrainedStage train_stage(const stages::ExperimentConfig& config, stages::ExperimentStage stage,
                                 const stages::SampleSource& samples, const StageInputs& inputs,
                                 const std::string& checkpoint_dir, const stages::StageRuntime& runtime,
                                 const std::function<void(model::CenterPointImpl&)>& prepare);

// Results rows of an evaluation (one per class), for CompleteAssignment.
std::vector<v1::ResultRow> result_rows(const stages::ExperimentConfig& config,
                                       const stages::DetectionEvaluation& evaluation);

}  // namespace toda::worker
