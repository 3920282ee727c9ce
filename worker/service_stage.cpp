#include "worker/service_stage.h"

#include <stdexcept>

namespace toda::worker {

using stages::ExperimentStage;

stages::ExperimentStage experiment_stage(v1::Stage stage) {
  switch (stage) {
    case v1::STAGE_TARGETMIX: return ExperimentStage::kTargetMix;
    case v1::STAGE_PSEUDO_LABEL: return ExperimentStage::kPseudoLabel;
    case v1::STAGE_ADVMIX: return ExperimentStage::kAdvMix;
    case v1::STAGE_EVALUATE: return ExperimentStage::kEvaluate;
    default: throw std::invalid_argument("assignment names no stage");
  }
}

stages::ExperimentConfig assignment_config(const v1::Assignment& assignment, const std::string& config_root) {
  return stages::parse_experiment_config_text(assignment.config_yaml(),
                                              "experiment " + assignment.experiment_id() + " config", config_root);
}

StageInputs stage_inputs(const v1::Assignment& assignment, const std::string& artifact_root) {
  StageInputs in;
  for (const auto& a : assignment.inputs()) {
    std::string path = a.uri();
    if (path.rfind("file://", 0) == 0) path = path.substr(7);
    if (!path.empty() && path.front() != '/' && !artifact_root.empty()) path = artifact_root + "/" + path;
    if (!a.final()) continue;
    if (a.kind() == v1::ARTIFACT_KIND_CHECKPOINT && a.stage() == v1::STAGE_TARGETMIX) in.teacher_checkpoint = path;
    if (a.kind() == v1::ARTIFACT_KIND_CHECKPOINT && a.stage() == v1::STAGE_ADVMIX) in.student_checkpoint = path;
    if (a.kind() == v1::ARTIFACT_KIND_PSEUDO_LABELS) in.pseudo_labels = path;
  }
  return in;
}

stages::DataNeeds augmenter_data_needs(const stages::ExperimentConfig& config, ExperimentStage stage) {
  return stages::sample_source_data_needs(config, stage);
}

stages::DataNeeds trainer_data_needs(const stages::ExperimentConfig&, ExperimentStage stage, int rank) {
  stages::DataNeeds n{false, false, false};
  if (rank != 0) return n;
  if (stage == ExperimentStage::kPseudoLabel) n.target_train = true;
  if (stage == ExperimentStage::kEvaluate) n.target_val = true;
  return n;
}

const stages::StageTraining& stage_training(const stages::ExperimentConfig& config, ExperimentStage stage) {
  return stages::stage_training_settings(config, stage);
}

bool stage_has_two_views(const stages::ExperimentConfig& config, ExperimentStage stage) {
  return stage == ExperimentStage::kAdvMix && config.stage2 && config.stage2->consistency;
}

std::shared_ptr<const stages::SampleSource> stage_sample_source(const stages::ExperimentConfig& config,
                                                                const stages::ExperimentData& data,
                                                                ExperimentStage stage, const StageInputs& inputs) {
  if (stage == ExperimentStage::kTargetMix) return stages::make_targetmix_source(config, data);
  if (stage == ExperimentStage::kAdvMix) {
    if (inputs.pseudo_labels.empty())
      throw std::invalid_argument("advmix: the assignment carries no pseudo-label artifact");
    return stages::make_advmix_source(config, data, inputs.pseudo_labels);
  }
  throw std::invalid_argument(std::string("stage ") + stages::to_string(stage) + " has no training samples");
}

stages::TrainedStage train_stage(const stages::ExperimentConfig& config, ExperimentStage stage,
                                 const stages::SampleSource& samples, const StageInputs& inputs,
                                 const std::string& checkpoint_dir, const stages::StageRuntime& runtime,
                                 const std::function<void(model::CenterPointImpl&)>& prepare) {
  stages::StageRuntime rt = runtime;
  rt.samples = &samples;
  if (prepare) rt.prepare = prepare;
  rt.loader_threads = 0;  // the samples arrive built; reading them in order needs no threads
  const stages::ExperimentData streamed;  // nothing to read: the stage trains on `samples`
  if (stage == ExperimentStage::kTargetMix) return stages::run_targetmix_stage(config, streamed, checkpoint_dir, rt);
  if (stage == ExperimentStage::kAdvMix) {
    if (inputs.teacher_checkpoint.empty())
      throw std::invalid_argument("advmix: the assignment carries no stage-1 checkpoint");
    return stages::run_advmix_stage(config, streamed, inputs.teacher_checkpoint, inputs.pseudo_labels, checkpoint_dir,
                                    rt);
  }
  throw std::invalid_argument(std::string("stage ") + stages::to_string(stage) + " does not train");
}

std::vector<v1::ResultRow> result_rows(const stages::ExperimentConfig& config,
                                       const stages::DetectionEvaluation& evaluation) {
  std::vector<v1::ResultRow> rows;
  for (const auto& c : evaluation.classes) {
    v1::ResultRow row;
    row.set_run(config.name);
    row.set_split("target_val");
    row.set_object_class(c.name);
    row.set_ap(c.mean_distance_ap);
    row.set_nds(evaluation.nd_score);
    (*row.mutable_metrics())["kitti_ap3d_r40"] = c.kitti_ap3d_r40;
    (*row.mutable_metrics())["kitti_apbev_r40"] = c.kitti_apbev_r40;
    (*row.mutable_metrics())["ate"] = c.ate;
    (*row.mutable_metrics())["ase"] = c.ase;
    (*row.mutable_metrics())["aoe"] = c.aoe;
    (*row.mutable_metrics())["num_ground_truth"] = static_cast<double>(c.num_ground_truth);
    (*row.mutable_metrics())["mean_ap"] = evaluation.mean_ap;
    (*row.mutable_metrics())["val_frames"] = static_cast<double>(evaluation.num_frames);
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace toda::worker
