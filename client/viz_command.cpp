#include "client/viz_command.h"

#include <spdlog/spdlog.h>

#include <filesystem>
#include <memory>

#include "augment/augment_pipeline.h"
#include "augment/pipeline_sample_codec.h"
#include "client/augment_command.h"
#include "client/bev_render.h"

namespace toda::client {

namespace {

namespace aug = toda::augment;

struct VizBevOptions {
  SampleSourceOptions source;
  std::string sample_file;
  std::string pipeline;
  std::uint64_t seed = 0, epoch = 0, index = 0;
  std::string show = "primary";
  std::string color = "intensity";
  bool no_boxes = false;
  bool no_sectors = false;
  double extent = 54.0;
  int size = 800;
  std::string out;
};

int run_viz_bev(const VizBevOptions& o) {
  BevRenderOptions render;
  render.size = o.size;
  render.half_extent = o.extent;
  render.coloring = parse_point_coloring(o.color);
  render.draw_boxes = !o.no_boxes;

  aug::Sample sample;
  if (!o.sample_file.empty()) {
    if (!o.pipeline.empty()) throw std::invalid_argument("--sample is already augmented: drop --pipeline");
    sample = aug::read_sample_file(o.sample_file);
  } else if (o.pipeline.empty()) {
    const bool partner = aug::parse_input_slot(o.show) == aug::InputSlot::kPartner;
    LoadedSample loaded = load_sample(o.source, o.index, partner, false);
    sample = partner ? std::move(*loaded.inputs.partner) : std::move(loaded.inputs.primary);
  } else {
    const aug::PipelineConfig config = aug::load_pipeline_config(o.pipeline);
    LoadedSample loaded = load_sample(o.source, o.index, aug::reads_partner(config), aug::needs_database(config));
    const aug::AugmentPipeline pipeline(config, loaded.database);
    aug::PipelineResult result = pipeline.run(std::move(loaded.inputs), {o.seed, o.epoch, o.index});
    if (!o.no_sectors)
      for (const auto& t : result.trace)
        if (t.type == aug::OpType::kTargetMix && t.applied) render.sectors = t.sectors;
    sample = std::move(result.sample);
  }
  const RgbImage image = render_bev(sample, render);
  write_png(o.out, image);
  spdlog::info("viz bev: {} ({} points, {} boxes, {} sectors) -> {} ({} bytes)", sample.frame.frame_id,
               sample.frame.points.size(), sample.frame.boxes.size(), render.sectors.size(), o.out,
               std::filesystem::file_size(o.out));
  return 0;
}

}  // namespace

void add_viz_commands(CLI::App& app, int& exit_code) {
  auto* viz = app.add_subcommand("viz", "Pictures of scans and augmented samples");
  viz->require_subcommand(1);
  auto o = std::make_shared<VizBevOptions>();
  auto* bev = viz->add_subcommand("bev", "Bird's-eye-view PNG of a scan or an augmented sample");
  bev->add_option("--sample", o->sample_file, "A sample written by `toda augment --out`")->check(CLI::ExistingFile);
  add_sample_source_options(bev, o->source);
  bev->add_option("--pipeline", o->pipeline, "Run this pipeline first")->check(CLI::ExistingFile);
  bev->add_option("--seed", o->seed, "Experiment seed (with --pipeline)");
  bev->add_option("--epoch", o->epoch, "Epoch (with --pipeline)");
  bev->add_option("--index", o->index, "Sample index");
  bev->add_option("--show", o->show, "Without --pipeline: which input to draw")
      ->check(CLI::IsMember({"primary", "partner"}));
  bev->add_option("--color", o->color, "Point colours")->check(CLI::IsMember({"intensity", "height", "origin"}));
  bev->add_flag("--no-boxes", o->no_boxes, "Do not draw boxes");
  bev->add_flag("--no-sectors", o->no_sectors, "Do not draw TargetMix sectors");
  bev->add_option("--extent", o->extent, "Metres shown on each side of the sensor")->check(CLI::Range(1.0, 1000.0));
  bev->add_option("--size", o->size, "Picture side in pixels")->check(CLI::Range(16, 8192));
  bev->add_option("--out", o->out, "Output PNG")->required();
  bev->callback([o, &exit_code] {
    try {
      exit_code = run_viz_bev(*o);
    } catch (const std::exception& e) {
      spdlog::error("viz bev: {}", e.what());
      exit_code = 1;
    }
  });
}

}  // namespace toda::client
