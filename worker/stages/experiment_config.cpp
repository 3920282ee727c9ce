#include "worker/stages/experiment_config.h"

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include "augment/data/synth/yaml_fields.h"
#include "augment/experiment_schema.h"

namespace toda::stages {
namespace {

// The document's reading and validation is augment/experiment_schema.h's,
// which the coordinator applies at submission too; this only converts it.
DatasetSpec dataset_spec(const toda::augment::DatasetEntry& entry) {
  DatasetSpec spec;
  spec.location = entry.location;
  spec.limit = entry.limit;
  spec.split_as_written = entry.split_as_written;
  return spec;
}

StageTraining stage_training(const toda::augment::ExperimentSchemaTraining& t) {
  StageTraining out;
  out.epochs = t.epochs;
  out.batch_size = t.batch_size;
  out.lr = t.lr;
  return out;
}

ExperimentStage stage_of(const std::string& name) {
  for (ExperimentStage s : {ExperimentStage::kTargetMix, ExperimentStage::kPseudoLabel, ExperimentStage::kAdvMix,
                            ExperimentStage::kEvaluate}) {
    if (name == to_string(s)) return s;
  }
  throw std::logic_error("the schema passed an unknown stage '" + name + "'");
}

ExperimentConfig parse_root(const YAML::Node& root, const std::string& where, const std::string& base_dir) {
  toda::augment::ExperimentSchemaOptions options;
  options.base_dir = base_dir;
  const toda::augment::ExperimentSchema s = toda::augment::read_experiment_schema(root, where, options);
  ExperimentConfig c;
  c.source = where;
  c.name = s.name;
  c.description = s.description;
  for (const auto& stage : s.stages) c.stages.push_back(stage_of(stage));
  c.model_config = s.model_config;
  if (s.source_data) c.source_data = dataset_spec(*s.source_data);
  c.target_train = dataset_spec(s.target_train);
  c.target_val = dataset_spec(s.target_val);
  c.label_fraction = s.label_fraction;
  c.label_seed = s.label_seed;
  c.label_split_file = s.label_split_file;
  c.stage1.variant = parse_stage1_variant(s.stage1.variant);
  c.stage1.pipeline = s.stage1.pipeline;
  c.stage1.p_mix = s.stage1.p_mix;
  c.stage1.switches.ldm = s.stage1.ldm;
  c.stage1.switches.enhanced = s.stage1.enhanced;
  c.stage1.switches.polar_mix = s.stage1.polar_mix;
  c.stage1.unmixed_by_index = s.stage1.unmixed_by_index;
  c.stage1.training = stage_training(s.stage1.training);
  c.stage1.checkpoint = s.stage1.checkpoint;
  c.pseudo_labels.detection_threshold = s.pseudo_labels.detection_threshold;
  c.pseudo_labels.nms_iou = s.pseudo_labels.nms_iou;
  c.pseudo_labels.max_boxes = s.pseudo_labels.max_boxes;
  c.pseudo_labels.keep_threshold = s.pseudo_labels.keep_threshold;
  if (s.stage2) {
    Stage2Config s2;
    s2.am_pipeline = s.stage2->am_pipeline;
    s2.pm_pipeline = s.stage2->pm_pipeline;
    s2.adversarial = s.stage2->adversarial;
    s2.consistency = s.stage2->consistency;
    s2.mixup = s.stage2->mixup;
    s2.lambda = s.stage2->lambda;
    s2.p_am = s.stage2->p_am;
    s2.labelled_probability = s.stage2->labelled_probability;
    s2.consistency_term = s.stage2->consistency_term == "reference_l1_sq" ? toda::model::ConsistencyTerm::kReferenceL1Sq
                                                                          : toda::model::ConsistencyTerm::kPaperL2;
    s2.match_gate_m2 = s.stage2->match_gate_m2;
    s2.training = stage_training(s.stage2->training);
    c.stage2 = s2;
  }
  c.seed = s.seed;
  c.device = s.device;
  c.bf16 = s.bf16;
  c.sync_batchnorm = s.sync_batchnorm;
  c.loader_threads = s.loader_threads;
  c.eval_batch_size = s.eval_batch_size;
  c.checkpoint_every_steps = s.checkpoint_every_steps;
  c.eval_every_epochs = s.eval_every_epochs;
  c.min_box_points = s.min_box_points;
  c.output_dir = s.output_dir;
  c.compare_source_only = s.compare_source_only;
  c.compare_oracle = s.compare_oracle;
  return c;
}

ExperimentConfig parse_document(YAML::Node doc, const std::string& where, const std::string& base_dir,
                                const std::vector<std::string>& overrides) {
  return parse_root(toda::augment::merge_experiment_document(std::move(doc), where, base_dir, overrides), where,
                    base_dir);
}

}  // namespace

const char* to_string(ExperimentStage stage) {
  switch (stage) {
    case ExperimentStage::kTargetMix: return "targetmix";
    case ExperimentStage::kPseudoLabel: return "pseudo_label";
    case ExperimentStage::kAdvMix: return "advmix";
    case ExperimentStage::kEvaluate: return "evaluate";
  }
  return "?";
}

bool ExperimentConfig::runs(ExperimentStage stage) const {
  return std::find(stages.begin(), stages.end(), stage) != stages.end();
}

ExperimentConfig load_experiment_config(const std::string& yaml_path, const std::vector<std::string>& overrides) {
  const std::string folder = std::filesystem::path(yaml_path).parent_path().string();
  return parse_document(toda::data::synth::load_yaml_file(yaml_path), yaml_path, folder.empty() ? "." : folder,
                        overrides);
}

ExperimentConfig parse_experiment_config_text(const std::string& yaml_text, const std::string& where,
                                              const std::string& base_dir, const std::vector<std::string>& overrides) {
  return parse_document(toda::data::synth::parse_yaml_text(yaml_text, where), where, base_dir, overrides);
}

std::string stage_dir(const ExperimentConfig& config, ExperimentStage stage) {
  return config.output_dir + "/" + to_string(stage);
}

std::string pseudo_label_artifact_path(const ExperimentConfig& config) {
  return stage_dir(config, ExperimentStage::kPseudoLabel) + "/pseudo_labels.todapl";
}

std::string results_path(const ExperimentConfig& config) { return config.output_dir + "/results.json"; }

}  // namespace toda::stages
