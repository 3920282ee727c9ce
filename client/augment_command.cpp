#include "client/augment_command.h"

#include <spdlog/spdlog.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>

#include "augment/data/dataset.h"
#include "augment/data/dataset_registry.h"
#include "augment/data/synth/frame_synthesizer.h"
#include "augment/data/synth/synth_config.h"
#include "augment/pipeline_sample_codec.h"

namespace toda::client {

namespace {

namespace aug = toda::augment;

struct AugmentOptions {
  SampleSourceOptions source;
  std::string pipeline;
  std::uint64_t seed = 0;
  std::uint64_t epoch = 0;
  std::uint64_t index = 0;
  std::string out;
};

// FORMAT:ROOT[:SPLIT]; the split is the text after a second ':'.
data::DatasetLocation parse_location(const std::string& spec, const char* option) {
  const auto first = spec.find(':');
  if (first == std::string::npos || first + 1 >= spec.size())
    throw std::invalid_argument(std::string(option) + " '" + spec + "': expected FORMAT:ROOT[:SPLIT]");
  data::DatasetLocation loc;
  try {
    loc.kind = data::parse_dataset_kind(spec.substr(0, first));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string(option) + " '" + spec + "': " + e.what());
  }
  const std::string rest = spec.substr(first + 1);
  const auto last = rest.rfind(':');
  loc.root = last == std::string::npos ? rest : rest.substr(0, last);
  loc.split = last == std::string::npos ? "" : rest.substr(last + 1);
  if (loc.root.empty()) throw std::invalid_argument(std::string(option) + " '" + spec + "': empty root");
  return loc;
}

// A frame source: a dataset on disk or one domain of a synthetic benchmark.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual std::int64_t size() const = 0;
  virtual data::Frame frame(std::int64_t i) = 0;
  virtual std::string name() const = 0;
};

class DatasetSource final : public FrameSource {
 public:
  explicit DatasetSource(const data::DatasetLocation& loc)
      : reader_(data::open_dataset_reader(loc)), name_(std::string(data::to_string(loc.kind)) + ":" + loc.root) {}
  std::int64_t size() const override { return static_cast<std::int64_t>(reader_->frame_ids().size()); }
  data::Frame frame(std::int64_t i) override { return reader_->read(reader_->frame_ids()[static_cast<std::size_t>(i)]); }
  std::string name() const override { return name_; }

 private:
  std::unique_ptr<data::DatasetReader> reader_;
  std::string name_;
};

class SyntheticSource final : public FrameSource {
 public:
  SyntheticSource(const data::synth::SynthDomain& domain, std::string split)
      : synth_(domain), split_(std::move(split)), frames_(domain.frames(split_)) {}
  std::int64_t size() const override { return frames_; }
  data::Frame frame(std::int64_t i) override { return synth_.generate(split_, i); }
  std::string name() const override { return "synthetic " + synth_.domain().name + "/" + split_; }

 private:
  data::synth::FrameSynthesizer synth_;
  std::string split_;
  std::int64_t frames_;
};

data::Frame pick(FrameSource& source, std::int64_t requested, std::uint64_t index, const char* option) {
  const std::int64_t n = source.size();
  if (n <= 0) throw data::DatasetError(source.name() + ": no frames");
  if (requested >= n)
    throw std::invalid_argument(std::string(option) + " " + std::to_string(requested) + " is past the " +
                                std::to_string(n) + " frames of " + source.name());
  const std::int64_t i = requested >= 0 ? requested : static_cast<std::int64_t>(index % static_cast<std::uint64_t>(n));
  return source.frame(i);
}

aug::PointGradient read_gradient(const std::string& path, std::int64_t points) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw data::DatasetError(path + ": cannot open the gradient file");
  std::ostringstream bytes;
  bytes << in.rdbuf();
  const std::string b = bytes.str();
  if (static_cast<std::int64_t>(b.size()) != points * 12)
    throw data::DatasetError(path + ": " + std::to_string(b.size()) + " bytes, but the primary scan's " +
                             std::to_string(points) + " points need " + std::to_string(points * 12) +
                             " (3 little-endian float32 per point)");
  aug::PointGradient g(points, 3);
  for (std::int64_t i = 0; i < 3 * points; ++i) {
    std::uint32_t bits = 0;
    for (int k = 0; k < 4; ++k)
      bits |= static_cast<std::uint32_t>(static_cast<unsigned char>(b[static_cast<std::size_t>(4 * i + k)])) << (8 * k);
    float v;
    std::memcpy(&v, &bits, 4);
    g.data()[i] = v;
  }
  return g;
}

std::string hex64(std::uint64_t v) {
  char buf[24];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

int run_augment(const AugmentOptions& o) {
  const aug::PipelineConfig config = aug::load_pipeline_config(o.pipeline);
  LoadedSample loaded = load_sample(o.source, o.index, aug::reads_partner(config), aug::needs_database(config));
  const aug::AugmentPipeline pipeline(config, loaded.database);
  if (pipeline.needs_partner() && !loaded.inputs.partner)
    throw std::invalid_argument(o.pipeline + " reads a partner frame: give --partner or --synthetic");
  const std::string primary_id = loaded.inputs.primary.frame.frame_id;
  const std::string partner_id = loaded.inputs.partner ? loaded.inputs.partner->frame.frame_id : "";
  const aug::SampleKey key{o.seed, o.epoch, o.index};
  const aug::PipelineResult result = pipeline.run(std::move(loaded.inputs), key);
  const std::string bytes = aug::encode_sample(result.sample);
  {
    std::ofstream out(o.out, std::ios::binary | std::ios::trunc);
    if (!out) throw data::DatasetError(o.out + ": cannot open for writing");
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) throw data::DatasetError(o.out + ": write failed");
  }
  const nlohmann::json summary = {{"pipeline", o.pipeline},
                                  {"seed", o.seed},
                                  {"epoch", o.epoch},
                                  {"index", o.index},
                                  {"primary", primary_id},
                                  {"partner", partner_id},
                                  {"points", result.sample.frame.points.size()},
                                  {"boxes", result.sample.frame.boxes.size()},
                                  {"bytes", bytes.size()},
                                  {"fingerprint", hex64(aug::fingerprint(bytes))},
                                  {"out", o.out},
                                  {"trace", trace_json(config, result.trace)}};
  std::cout << summary.dump() << "\n";
  spdlog::info("augment: sample {} -> {} ({} points, {} boxes, fingerprint {})", o.index, o.out,
               result.sample.frame.points.size(), result.sample.frame.boxes.size(), hex64(aug::fingerprint(bytes)));
  return 0;
}

}  // namespace

void add_sample_source_options(CLI::App* cmd, SampleSourceOptions& o) {
  cmd->add_option("--synthetic", o.synthetic,
                  "Synthetic benchmark config: primary = source-domain frame, partner = target-domain frame")
      ->check(CLI::ExistingFile);
  cmd->add_option("--split", o.split, "Synthetic: the primary's split (default train)");
  cmd->add_option("--partner-split", o.partner_split, "Synthetic: the partner's split (default: --split)");
  cmd->add_option("--primary-domain", o.primary_domain, "Synthetic: the primary's domain (stage 2: target)")
      ->check(CLI::IsMember({"source", "target"}));
  cmd->add_option("--primary", o.primary, "Primary dataset FORMAT:ROOT[:SPLIT] (kitti, nuscenes, waymo)");
  cmd->add_option("--partner", o.partner, "Partner dataset FORMAT:ROOT[:SPLIT]");
  cmd->add_option("--database", o.database, "gt_sampling database dataset FORMAT:ROOT[:SPLIT] (default: the partner's)");
  cmd->add_option("--primary-frame", o.primary_frame, "Primary frame number (default: index mod frames)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--partner-frame", o.partner_frame, "Partner frame number (default: index mod frames)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--database-frames", o.database_frames, "Labelled frames the gt_sampling database is built from")
      ->check(CLI::Range(1, 1000000));
  cmd->add_flag("--pseudo-labelled", o.pseudo_labelled, "The primary's boxes are pseudo-labels (adversarial applies)");
  cmd->add_option("--gradient", o.gradient, "The primary's d(loss)/d(xyz): float32 x 3 per point, little-endian");
}

LoadedSample load_sample(const SampleSourceOptions& o, std::uint64_t index, bool want_partner, bool want_database) {
  if (!o.synthetic.empty() && !o.primary.empty())
    throw std::invalid_argument("give either --synthetic or --primary, not both");
  if (o.synthetic.empty() && o.primary.empty()) throw std::invalid_argument("no input: give --synthetic or --primary");
  std::unique_ptr<FrameSource> primary, partner, database;
  if (!o.synthetic.empty()) {
    const auto config = data::synth::load_synth_config(o.synthetic);
    const std::string partner_split = o.partner_split.empty() ? o.split : o.partner_split;
    primary = std::make_unique<SyntheticSource>(config.domain(o.primary_domain), o.split);
    if (want_partner) partner = std::make_unique<SyntheticSource>(config.target, partner_split);
    if (want_database) database = std::make_unique<SyntheticSource>(config.target, partner_split);
  } else {
    primary = std::make_unique<DatasetSource>(parse_location(o.primary, "--primary"));
    if (want_partner && !o.partner.empty())
      partner = std::make_unique<DatasetSource>(parse_location(o.partner, "--partner"));
    if (want_database) {
      const std::string spec = o.database.empty() ? o.partner : o.database;
      if (spec.empty()) throw std::invalid_argument("gt_sampling needs a labelled dataset: give --database or --partner");
      database = std::make_unique<DatasetSource>(parse_location(spec, "--database"));
    }
  }

  LoadedSample out;
  data::Frame frame = pick(*primary, o.primary_frame, index, "--primary-frame");
  std::optional<aug::PointGradient> gradient;
  if (!o.gradient.empty()) gradient = read_gradient(o.gradient, frame.points.size());
  const bool target_primary = !o.synthetic.empty() && o.primary_domain == "target";
  out.inputs.primary = aug::make_sample(std::move(frame), target_primary ? aug::Origin::kTarget : aug::Origin::kSource,
                                        o.pseudo_labelled ? aug::FrameLabels::kPseudo : aug::FrameLabels::kGroundTruth,
                                        std::move(gradient));
  if (partner)
    out.inputs.partner = aug::make_sample(pick(*partner, o.partner_frame, index, "--partner-frame"), aug::Origin::kTarget);
  if (database) {
    const std::int64_t n = std::min<std::int64_t>(o.database_frames, database->size());
    for (std::int64_t i = 0; i < n; ++i) out.database.push_back(database->frame(i));
  }
  return out;
}

nlohmann::json trace_json(const aug::PipelineConfig& config, const std::vector<aug::OpTrace>& trace) {
  nlohmann::json entries = nlohmann::json::array();
  for (const auto& t : trace) {
    nlohmann::json e = {{"op", t.op_index},
                        {"name", aug::op_spec(config.ops.at(t.op_index).type).name},
                        {"input", aug::to_string(t.slot)},
                        {"applied", t.applied},
                        {"seed", hex64(t.seed)},
                        {"points", {t.points_in, t.points_out}},
                        {"boxes", {t.boxes_in, t.boxes_out}}};
    if (!t.sectors.empty()) {
      nlohmann::json sectors = nlohmann::json::array();
      for (const auto& s : t.sectors) sectors.push_back({s.start, s.width});
      e["sectors"] = sectors;
    }
    if (t.transform)
      e["transform"] = {{"flip_x", t.transform->flip_x},
                        {"flip_y", t.transform->flip_y},
                        {"rotation", t.transform->rotation},
                        {"scale", t.transform->scale},
                        {"translation", {t.transform->translation.x(), t.transform->translation.y(),
                                         t.transform->translation.z()}}};
    if (t.lambda) e["lambda"] = *t.lambda;
    if (t.cutmix_rect)
      e["rect"] = {t.cutmix_rect->x_min, t.cutmix_rect->x_max, t.cutmix_rect->y_min, t.cutmix_rect->y_max};
    if (t.pasted_boxes) e["pasted_boxes"] = t.pasted_boxes;
    if (t.perturbed_boxes) e["perturbed_boxes"] = t.perturbed_boxes;
    entries.push_back(std::move(e));
  }
  return entries;
}

void add_augment_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<AugmentOptions>();
  auto* cmd = app.add_subcommand("augment",
                                 "Run an augmentation pipeline (configs/augment/*.yaml) on one sample and write its "
                                 "canonical bytes");
  cmd->add_option("--pipeline", o->pipeline, "Pipeline YAML")->required()->check(CLI::ExistingFile);
  cmd->add_option("--seed", o->seed, "Experiment seed");
  cmd->add_option("--epoch", o->epoch, "Epoch");
  cmd->add_option("--index", o->index, "Sample index");
  cmd->add_option("--out", o->out, "Output file (canonical sample bytes)")->required();
  add_sample_source_options(cmd, o->source);
  cmd->callback([o, &exit_code] {
    try {
      exit_code = run_augment(*o);
    } catch (const std::exception& e) {
      spdlog::error("augment: {}", e.what());
      exit_code = 1;
    }
  });
}

}  // namespace toda::client
