#include "worker/stages/experiment_runner.h"

#include <spdlog/spdlog.h>
#include <torch/nn/module.h>
#include <ATen/Context.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <utility>

#include "augment/data/dataset.h"
#include "augment/pipeline_config.h"
#include "model/checkpoint.h"
#include "model/detector_config.h"
#include "model/step_timeline.h"
#include "worker/stages/advmix_objective.h"
#include "worker/stages/advmix_sampler.h"
#include "worker/stages/frame_dataset.h"
#include "worker/stages/supervised_objective.h"

namespace toda::stages {
namespace {

using toda::data::Frame;

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void make_parent(const std::string& path) {
  const auto parent = std::filesystem::path(path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent);
}

std::string parent_folder(const std::string& path) {
  const std::string p = std::filesystem::path(path).parent_path().string();
  return p.empty() ? "." : p;
}

TrainedStage finish(TrainingSummary summary, const std::string& checkpoint_dir, int rank) {
  TrainedStage out;
  out.checkpoint = summary.last_checkpoint.empty() ? latest_checkpoint_path(checkpoint_dir) : summary.last_checkpoint;
  out.summary = std::move(summary);
  if (rank == 0 && !std::filesystem::exists(out.checkpoint)) {  // rank 0 writes the checkpoints
    throw std::runtime_error("training wrote no checkpoint at " + out.checkpoint);
  }
  return out;
}

std::string done_marker(const ExperimentConfig& config, ExperimentStage stage) {
  return stage_dir(config, stage) + "/done.json";
}

// The output recorded by a completed stage, or empty.
std::string completed_output(const ExperimentConfig& config, ExperimentStage stage) {
  const std::string marker = done_marker(config, stage);
  if (!std::filesystem::exists(marker)) return "";
  std::ifstream in(marker);
  nlohmann::json j;
  try {
    in >> j;
    const std::string output = j.at("output").get<std::string>();
    return std::filesystem::exists(output) ? output : "";
  } catch (const nlohmann::json::exception&) {
    return "";
  }
}

void mark_done(const ExperimentConfig& config, ExperimentStage stage, const std::string& output, double seconds) {
  const std::string marker = done_marker(config, stage);
  make_parent(marker);
  std::ofstream out(marker, std::ios::trunc);
  out << nlohmann::json{{"stage", to_string(stage)}, {"output", output}, {"seconds", seconds}}.dump() << "\n";
}

toda::model::DetectorConfig detector_config(const ExperimentConfig& config) {
  return toda::model::load_detector_config(config.model_config);
}

// The common tail of the training stages: the model on its device, the
// caller's prepare step, then the trainer. With eval_every_epochs, one
// process that holds the target val frames also evaluates during training.
TrainedStage train_stage_model(const ExperimentConfig& config, ExperimentStage stage, toda::model::CenterPointImpl& model,
                               const SampleSource& samples, TrainingObjective& objective,
                               const std::string& checkpoint_dir, const StageRuntime& runtime,
                               const ExperimentData& data) {
  TrainerOptions options = stage_trainer_options(config, stage, checkpoint_dir, runtime, samples.size());
  model.to(parse_training_device(config.device));
  if (runtime.prepare) runtime.prepare(model);
  std::filesystem::create_directories(checkpoint_dir);
  TrainerCallbacks callbacks;
  callbacks.progress = runtime.on_step;
  if (config.eval_every_epochs > 0 && runtime.world_size == 1 && !data.target_val.empty()) {
    options.eval_every_epochs = config.eval_every_epochs;
    EvaluationOptions eo;
    eo.batch_size = config.eval_batch_size;
    eo.bf16_autocast = config.bf16;
    callbacks.evaluate = [&data, eo](toda::model::CenterPointImpl& m, std::uint64_t) {
      return evaluate_detector(m, data.target_val, eo);
    };
  }
  return finish(train_detector(model, samples, objective, options, callbacks), checkpoint_dir, runtime.rank);
}

}  // namespace

StageProfile pseudo_label_profile(const PseudoLabelSummary& summary, const std::string& device) {
  StageProfile p;
  p.stage = to_string(ExperimentStage::kPseudoLabel);
  p.wall_seconds = summary.wall_seconds;
  p.steps = static_cast<std::int64_t>(summary.frames);
  p.samples = static_cast<std::int64_t>(summary.frames);
  p.samples_per_second = summary.wall_seconds > 0 ? static_cast<double>(summary.frames) / summary.wall_seconds : 0;
  const double other = summary.wall_seconds - summary.predict_seconds - summary.gradient_seconds - summary.write_seconds;
  p.phase_seconds = {{"predict", summary.predict_seconds},
                     {"adversarial_gradient", summary.gradient_seconds},
                     {"write", summary.write_seconds},
                     {"other", std::max(0.0, other)}};
  p.gpu_memory_peak_bytes = toda::model::peak_device_memory_bytes(parse_training_device(device));
  return p;
}

DataNeeds sample_source_data_needs(const ExperimentConfig& config, ExperimentStage stage) {
  DataNeeds n{false, false, false};
  if (stage == ExperimentStage::kTargetMix) {
    n.source = config.stage1.variant != Stage1Variant::kTargetOnly;
    n.target_train = config.stage1.variant != Stage1Variant::kSourceOnly;
  }
  if (stage == ExperimentStage::kAdvMix) n.target_train = true;
  return n;
}

DataNeeds data_needs(const ExperimentConfig& config) {
  DataNeeds n;
  const bool trains_stage1 = config.runs(ExperimentStage::kTargetMix) && config.stage1.checkpoint.empty();
  const DataNeeds stage1 = sample_source_data_needs(config, ExperimentStage::kTargetMix);
  n.source = trains_stage1 && stage1.source;
  n.target_train = (trains_stage1 && stage1.target_train) || config.runs(ExperimentStage::kPseudoLabel) ||
                   config.runs(ExperimentStage::kAdvMix);
  n.target_val = config.runs(ExperimentStage::kEvaluate);
  return n;
}

ExperimentData load_experiment_data(const ExperimentConfig& config, const DataNeeds& needs) {
  const toda::model::DetectorConfig detector = detector_config(config);
  FramePreprocessing train_prep = preprocessing_for(detector);
  train_prep.min_box_points = config.min_box_points;
  ExperimentData data;
  const int threads = std::max(1, config.loader_threads);  // decoding the splits, too
  if (needs.source) {
    if (!config.source_data) throw std::invalid_argument(config.source + ": the experiment needs data.source");
    FramePreprocessing source_prep = train_prep;
    source_prep.normalize_intensity = false;  // the stage-1 pipeline normalises (tanh for Waymo), once
    const auto start = std::chrono::steady_clock::now();
    data.source = std::make_shared<const std::vector<Frame>>(
        load_frames(config.source_data->location, source_prep, config.source_data->limit, threads));
    spdlog::info("{}: {} source frames ({:.1f} s)", config.name, data.source->size(), seconds_since(start));
  }
  if (needs.target_train) {
    std::vector<Frame> frames = load_frames(config.target_train.location, train_prep, config.target_train.limit, threads);
    std::vector<std::string> ids;
    ids.reserve(frames.size());
    for (const auto& f : frames) ids.push_back(f.frame_id);
    make_parent(config.label_split_file);
    data.split = toda::augment::load_or_make_label_split(config.label_split_file, ids, config.label_fraction,
                                                         config.label_seed);
    const std::set<std::string> labelled(data.split.labelled.begin(), data.split.labelled.end());
    auto l = std::make_shared<std::vector<Frame>>();
    auto u = std::make_shared<std::vector<Frame>>();
    auto truth = std::make_shared<std::vector<std::vector<toda::data::Box3D>>>();
    for (auto& f : frames) {
      if (labelled.count(f.frame_id)) {
        l->push_back(std::move(f));
      } else {
        truth->push_back(std::move(f.boxes));
        f.boxes.clear();  // unlabelled: its labels never enter training
        u->push_back(std::move(f));
      }
    }
    data.target_unlabelled_truth = std::move(truth);
    spdlog::info("{}: target train {} labelled ({:g}%, split {}) + {} unlabelled", config.name, l->size(),
                 config.label_fraction * 100, config.label_split_file, u->size());
    data.target_labelled = std::move(l);
    data.target_unlabelled = std::move(u);
  }
  if (needs.target_val) {
    FramePreprocessing val_prep = preprocessing_for(detector);
    val_prep.min_box_points = 0;  // the metrics drop empty ground truth themselves
    data.target_val = load_frames(config.target_val.location, val_prep, config.target_val.limit, threads);
    spdlog::info("{}: {} target val frames", config.name, data.target_val.size());
  }
  return data;
}

toda::model::CenterPoint load_detector(const ExperimentConfig& config, const std::string& checkpoint) {
  const toda::model::DetectorConfig detector = detector_config(config);
  if (!std::filesystem::exists(checkpoint)) {
    throw toda::data::DatasetError(config.name + ": checkpoint " + checkpoint + " does not exist");
  }
  toda::model::CenterPoint model(detector);
  toda::model::load_checkpoint(checkpoint, *model, nullptr, detector.name);
  model->to(parse_training_device(config.device));
  return model;
}

const StageTraining& stage_training_settings(const ExperimentConfig& config, ExperimentStage stage) {
  if (stage == ExperimentStage::kTargetMix) return config.stage1.training;
  if (stage == ExperimentStage::kAdvMix) {
    if (!config.stage2) throw std::invalid_argument(config.source + ": advmix needs a stage2 section");
    return config.stage2->training;
  }
  throw std::invalid_argument(std::string("stage ") + to_string(stage) + " does not train");
}

int fitted_global_batch(int batch_size, std::size_t dataset_size, int world_size) {
  if (batch_size < 1 || world_size < 1) {
    throw std::invalid_argument("batch size " + std::to_string(batch_size) + " and world size " +
                                std::to_string(world_size) + " must be >= 1");
  }
  if (dataset_size >= static_cast<std::size_t>(batch_size)) return batch_size;
  const int fitted = static_cast<int>(dataset_size) / world_size * world_size;
  if (fitted < 1) {
    throw std::invalid_argument(std::to_string(dataset_size) + " samples cannot fill one step of " +
                                std::to_string(world_size) + " ranks");
  }
  return fitted;
}

TrainerOptions stage_trainer_options(const ExperimentConfig& config, ExperimentStage stage_id,
                                     const std::string& checkpoint_dir, const StageRuntime& runtime,
                                     std::size_t dataset_size) {
  const StageTraining& training = stage_training_settings(config, stage_id);
  const std::string stage = to_string(stage_id);
  const toda::model::DetectorConfig detector = detector_config(config);
  TrainerOptions o;
  o.stage = stage;
  o.epochs = training.epochs;
  try {
    o.batch_size = fitted_global_batch(training.batch_size, dataset_size, runtime.world_size);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(stage + ": " + e.what());
  }
  if (o.batch_size != training.batch_size) {
    spdlog::warn("{}: {} samples, fewer than batch_size {}; training with batches of {}", stage, dataset_size,
                 training.batch_size, o.batch_size);
  }
  o.seed = config.seed;
  o.rank = runtime.rank;
  o.world_size = runtime.world_size;
  o.device = config.device;
  o.bf16 = config.bf16;
  o.checkpoint_dir = checkpoint_dir;
  o.checkpoint_every_steps = config.checkpoint_every_steps;
  o.resume = runtime.resume;
  o.loader_threads = runtime.loader_threads.value_or(config.loader_threads);
  o.log_path = parent_folder(checkpoint_dir) + "/train.jsonl";
  o.progress = runtime.progress;
  o.hooks = runtime.hooks;
  o.checkpoint_acknowledged = runtime.checkpoint_acknowledged;
  if (training.lr) {
    toda::model::OptimizerConfig optimizer = detector.optimizer;
    optimizer.lr = *training.lr;
    o.optimizer = optimizer;
  }
  return o;
}

std::unique_ptr<TargetMixSampler> make_targetmix_source(const ExperimentConfig& config, const ExperimentData& data) {
  const toda::augment::PipelineConfig pipeline =
      apply_stage1_switches(toda::augment::load_pipeline_config(config.stage1.pipeline), config.stage1.switches);
  TargetMixSamplerOptions so;
  so.variant = config.stage1.variant;
  so.seed = config.seed;
  so.p_mix = config.stage1.p_mix;
  so.unmixed_by_index = config.stage1.unmixed_by_index;
  return std::make_unique<TargetMixSampler>(pipeline, data.source, data.target_labelled, so);
}

std::unique_ptr<SampleSource> make_advmix_source(const ExperimentConfig& config, const ExperimentData& data,
                                                 const std::string& artifact_path) {
  if (!config.stage2) throw std::invalid_argument(config.source + ": advmix needs a stage2 section");
  const Stage2Config& s2 = *config.stage2;
  AdvMixSamplerOptions so;
  so.seed = config.seed;
  so.adversarial = s2.adversarial;
  so.mixup = s2.mixup;
  so.two_views = s2.consistency;
  so.p_am = s2.p_am;
  so.labelled_probability = s2.labelled_probability;
  auto artifact = std::make_shared<const toda::augment::PseudoLabelArtifactReader>(artifact_path);
  return std::make_unique<AdvMixSampler>(toda::augment::load_pipeline_config(s2.am_pipeline),
                                         toda::augment::load_pipeline_config(s2.pm_pipeline), data.target_unlabelled,
                                         data.target_labelled, std::move(artifact), so);
}

std::unique_ptr<TrainingObjective> make_stage_objective(const ExperimentConfig& config, ExperimentStage stage) {
  if (stage == ExperimentStage::kTargetMix) {
    SupervisedObjectiveOptions oo;
    oo.bf16_autocast = config.bf16;
    return std::make_unique<SupervisedObjective>(oo);
  }
  if (stage == ExperimentStage::kAdvMix) {
    if (!config.stage2) throw std::invalid_argument(config.source + ": advmix needs a stage2 section");
    const Stage2Config& s2 = *config.stage2;
    AdvMixObjectiveOptions oo;
    oo.consistency = s2.consistency;
    oo.lambda = s2.lambda;
    oo.cons.term = s2.consistency_term;
    oo.cons.match_gate_m2 = s2.match_gate_m2;
    oo.bf16_autocast = config.bf16;
    return std::make_unique<AdvMixObjective>(oo);
  }
  throw std::invalid_argument(std::string("stage ") + to_string(stage) + " has no training objective");
}

TrainedStage run_targetmix_stage(const ExperimentConfig& config, const ExperimentData& data,
                                 const std::string& checkpoint_dir, const StageRuntime& runtime) {
  std::unique_ptr<TargetMixSampler> built;
  const SampleSource* samples = runtime.samples;
  if (samples) {
    spdlog::info("{}: stage 1 ({}): {} samples per epoch, built elsewhere", config.name,
                 to_string(config.stage1.variant), samples->size());
  } else {
    built = make_targetmix_source(config, data);
    spdlog::info("{}: stage 1 ({}, {}): {} samples per epoch (p_mix {:g})", config.name,
                 to_string(config.stage1.variant), config.stage1.pipeline, built->size(), built->mix_probability());
    samples = built.get();
  }
  at::manual_seed(config.seed);
  toda::model::CenterPoint model(detector_config(config));
  const std::unique_ptr<TrainingObjective> objective = make_stage_objective(config, ExperimentStage::kTargetMix);
  return train_stage_model(config, ExperimentStage::kTargetMix, *model, *samples, *objective, checkpoint_dir, runtime,
                           data);
}

std::optional<PseudoLabelQuality> report_pseudo_label_quality(const ExperimentConfig& config,
                                                              const ExperimentData& data,
                                                              const std::string& artifact_path) {
  const auto& truth = data.target_unlabelled_truth;
  if (!truth || !data.target_unlabelled || truth->size() != data.target_unlabelled->size()) return std::nullopt;
  if (std::all_of(truth->begin(), truth->end(), [](const auto& boxes) { return boxes.empty(); }))
    return std::nullopt;  // the dataset has no boxes for them
  std::vector<std::string> ids;
  ids.reserve(data.target_unlabelled->size());
  for (const Frame& f : *data.target_unlabelled) ids.push_back(f.frame_id);
  try {
    const PseudoLabelQuality q =
        measure_pseudo_label_quality(artifact_path, ids, *truth, detector_config(config).class_names());
    spdlog::info("{}: pseudo-labels against the unlabelled scans' hidden boxes: AP {:.1f}, recall {:.1f} % at "
                 "precision {:.1f} % (2 m), {} kept boxes for {} hidden ones over {} frames",
                 config.name, 100 * q.mean_ap, 100 * q.recall, 100 * q.precision, q.kept_boxes, q.truth_boxes,
                 q.frames);
    return q;
  } catch (const std::exception& e) {  // a report: it never fails the experiment
    spdlog::warn("{}: pseudo-label quality not measured: {}", config.name, e.what());
    return std::nullopt;
  }
}

PseudoLabelSummary run_pseudo_label_stage(const ExperimentConfig& config, const ExperimentData& data,
                                          const std::string& teacher_checkpoint, const std::string& artifact_path) {
  if (!data.target_unlabelled || data.target_unlabelled->empty()) {
    throw std::invalid_argument(config.name + ": pseudo_label: no unlabelled target frames (label fraction " +
                                std::to_string(config.label_fraction) + ")");
  }
  auto teacher = load_detector(config, teacher_checkpoint);
  toda::model::reset_peak_device_memory(teacher->device());  // the pass's own high-water mark
  PseudoLabellingOptions o;
  o.filter = config.pseudo_labels;
  o.predict_batch_size = config.eval_batch_size;
  o.gradient_batch_size = config.eval_batch_size;
  o.bf16_autocast = config.bf16;
  make_parent(artifact_path);
  return write_pseudo_label_artifact(*teacher, *data.target_unlabelled, artifact_path, config.name, teacher_checkpoint,
                                     o, [&](std::size_t done, std::size_t total) {
                                       spdlog::info("{}: pseudo_label {}/{} frames", config.name, done, total);
                                     });
}

TrainedStage run_advmix_stage(const ExperimentConfig& config, const ExperimentData& data,
                              const std::string& teacher_checkpoint, const std::string& artifact_path,
                              const std::string& checkpoint_dir, const StageRuntime& runtime) {
  if (!config.stage2) throw std::invalid_argument(config.source + ": advmix needs a stage2 section");
  if (teacher_checkpoint.empty()) throw std::invalid_argument(config.name + ": advmix: no stage-1 checkpoint");
  const Stage2Config& s2 = *config.stage2;
  std::unique_ptr<SampleSource> built;
  if (!runtime.samples) built = make_advmix_source(config, data, artifact_path);
  const SampleSource& samples = runtime.samples ? *runtime.samples : *built;
  const std::unique_ptr<TrainingObjective> objective = make_stage_objective(config, ExperimentStage::kAdvMix);
  spdlog::info("{}: stage 2 (AdvMix: adversarial {}, consistency {} x {:g}, mixup {}): {} samples per epoch",
               config.name, s2.adversarial, s2.consistency, s2.lambda, s2.mixup, samples.size());
  auto student = load_detector(config, teacher_checkpoint);  // the student starts as the teacher
  return train_stage_model(config, ExperimentStage::kAdvMix, *student, samples, *objective, checkpoint_dir, runtime,
                           data);
}

DetectionEvaluation run_evaluation_stage(const ExperimentConfig& config, const ExperimentData& data,
                                         const std::string& checkpoint, const std::string& metrics_path) {
  if (data.target_val.empty()) throw std::invalid_argument(config.name + ": evaluate: no target val frames");
  auto model = load_detector(config, checkpoint);
  EvaluationOptions o;
  o.batch_size = config.eval_batch_size;
  o.bf16_autocast = config.bf16;
  const DetectionEvaluation e = evaluate_detector(*model, data.target_val, o);
  if (!metrics_path.empty()) {
    make_parent(metrics_path);
    std::ofstream out(metrics_path, std::ios::trunc);
    out << e.to_json().dump(2) << "\n";
    if (!out) throw toda::data::DatasetError(metrics_path + ": cannot write the metrics");
  }
  return e;
}

ResultRow run_experiment(const ExperimentConfig& config, const StageRuntime& runtime) {
  const auto start = std::chrono::steady_clock::now();
  std::filesystem::create_directories(config.output_dir);
  ResultRow row;
  row.name = config.name;
  row.description = config.description;
  row.label_fraction = config.label_fraction;
  row.seed = config.seed;
  row.device = config.device;
  const ExperimentData data = load_experiment_data(config, data_needs(config));
  row.stage_seconds.push_back({"load", seconds_since(start)});

  std::string model_checkpoint = config.stage1.checkpoint;
  auto timed = [&](ExperimentStage stage, const std::function<std::string()>& body) {
    const std::string previous = completed_output(config, stage);
    if (!previous.empty()) {
      spdlog::info("{}: {} already done ({}), skipped", config.name, to_string(stage), previous);
      row.stage_seconds.push_back({to_string(stage), 0.0});
      return previous;
    }
    const auto t0 = std::chrono::steady_clock::now();
    spdlog::info("{}: stage {} ...", config.name, to_string(stage));
    const std::string output = body();
    const double seconds = seconds_since(t0);
    mark_done(config, stage, output, seconds);
    row.stage_seconds.push_back({to_string(stage), seconds});
    spdlog::info("{}: stage {} done in {:.1f} s", config.name, to_string(stage), seconds);
    return output;
  };

  if (config.runs(ExperimentStage::kTargetMix) && model_checkpoint.empty()) {
    model_checkpoint = timed(ExperimentStage::kTargetMix, [&] {
      TrainedStage trained = run_targetmix_stage(
          config, data, stage_dir(config, ExperimentStage::kTargetMix) + "/checkpoints", runtime);
      row.profiles.push_back(std::move(trained.summary.profile));
      return trained.checkpoint;
    });
  }
  if (model_checkpoint.empty()) {
    throw std::invalid_argument(config.source + ": no stage-1 model: the targetmix stage does not run and "
                                                "stage1.checkpoint is not set");
  }
  std::string artifact;
  if (config.runs(ExperimentStage::kPseudoLabel)) {
    artifact = timed(ExperimentStage::kPseudoLabel, [&] {
      const PseudoLabelSummary summary =
          run_pseudo_label_stage(config, data, model_checkpoint, pseudo_label_artifact_path(config));
      row.profiles.push_back(pseudo_label_profile(summary, config.device));
      return pseudo_label_artifact_path(config);
    });
    if (const auto summary = read_pseudo_label_summary(artifact); summary && summary->frames > 0)
      row.pseudo_boxes_per_frame = static_cast<double>(summary->boxes) / static_cast<double>(summary->frames);
    row.pseudo_label_quality = report_pseudo_label_quality(config, data, artifact);
  }
  if (config.runs(ExperimentStage::kAdvMix)) {
    model_checkpoint = timed(ExperimentStage::kAdvMix, [&] {
      TrainedStage trained = run_advmix_stage(config, data, model_checkpoint, artifact,
                                              stage_dir(config, ExperimentStage::kAdvMix) + "/checkpoints", runtime);
      row.profiles.push_back(std::move(trained.summary.profile));
      return trained.checkpoint;
    });
  }
  row.checkpoint = model_checkpoint;
  if (config.runs(ExperimentStage::kEvaluate)) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::string metrics = stage_dir(config, ExperimentStage::kEvaluate) + "/metrics.json";
    const DetectionEvaluation e = run_evaluation_stage(config, data, model_checkpoint, metrics);
    row.ap = e.mean_ap;
    row.nds = e.nd_score;
    row.kitti_ap = e.classes.empty() ? 0.0 : e.classes.front().kitti_ap3d_r40;
    for (const auto& c : e.classes)
      if (c.name == "car") row.kitti_ap = c.kitti_ap3d_r40;
    row.val_frames = e.num_frames;
    row.stage_seconds.push_back({"evaluate", seconds_since(t0)});
  }
  if (!config.compare_source_only.empty() && !config.compare_oracle.empty() &&
      std::filesystem::exists(config.compare_source_only) && std::filesystem::exists(config.compare_oracle)) {
    set_closed_gaps(row, load_result_row(config.compare_source_only), load_result_row(config.compare_oracle));
  }
  row.total_seconds = seconds_since(start);
  save_result_row(results_path(config), row);
  return row;
}

}  // namespace toda::stages
