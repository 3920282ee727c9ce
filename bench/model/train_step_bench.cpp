// train_step_bench: samples/s of one CenterPoint-pillar training step
// (forward, targets, loss, backward, clip, adam_onecycle), on synthetic
// nuScenes-like scans, and the batch written for the PyTorch-eager peer.
//
//   ./build/bench/train_step_bench [--model configs/models/centerpoint_pillar_nuscenes.yaml]
//       [--benchmark configs/benchmarks/synthetic_waymo_to_nuscenes.yaml] [--domain target]
//       [--batch-size 4] [--steps 30] [--warmup 5] [--no-bf16] [--cpu] [--write-batch /tmp/batch.bin]
//
// bench/run_train_step_bench.sh runs this and bench/peers/centerpoint_pillar_torch.py
// on the same batch in one call and prints the ratio.
#include <ATen/ops/zeros.h>
#include <torch/cuda.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench/bench_cli.h"
#include "augment/data/synth/frame_synthesizer.h"
#include "augment/data/synth/synth_config.h"
#include "augment/intensity_normalization.h"
#include "model/centerpoint.h"
#include "model/detection_batch.h"
#include "model/detector_config.h"
#include "model/detector_training.h"
#include "model/one_cycle_optimizer.h"

using namespace toda;

namespace {

struct Args {
  std::string model = "configs/models/centerpoint_pillar_nuscenes.yaml";
  std::string benchmark = "configs/benchmarks/synthetic_waymo_to_nuscenes.yaml";
  std::string domain = "target";
  int batch_size = 4;
  int steps = 30;
  int warmup = 5;
  bool bf16 = true;
  bool cpu = false;
  std::string write_batch;
};

Args parse(int argc, char** argv) {
  Args a;
  CLI::App app{"train_step_bench: samples/s of one CenterPoint-pillar training step", "train_step_bench"};
  toda::bench::add_scan_options(app, a.model, a.benchmark);
  app.add_option("--domain", a.domain, "the benchmark's domain the scans come from");
  app.add_option("--batch-size", a.batch_size, "frames per step");
  app.add_option("--steps", a.steps, "timed steps");
  app.add_option("--warmup", a.warmup, "untimed steps first");
  app.add_flag("!--no-bf16", a.bf16, "fp32 on the GPU (default: bf16 autocast)");
  app.add_flag("--cpu", a.cpu, "run on the CPU even where CUDA is available");
  app.add_option("--write-batch", a.write_batch, "write the batch for the PyTorch-eager peer");
  toda::bench::parse_bench_args(app, argc, argv);
  if (a.batch_size < 1 || a.steps < 1 || a.warmup < 0) throw std::invalid_argument("bad sizes");
  return a;
}

// The peer's input: "TODABT01", int64 batch_size, N, B, M, then float32
// points [N, 5] and boxes [B, M, 8], little-endian.
void write_batch_file(const std::string& path, const model::DetectionBatch& batch) {
  const at::Tensor points = batch.points.contiguous().cpu();
  const at::Tensor boxes = batch.gt_boxes.contiguous().cpu();
  std::ofstream out(path, std::ios::binary);
  out.write("TODABT01", 8);
  const std::int64_t header[4] = {batch.batch_size, points.size(0), boxes.size(0), boxes.size(1)};
  out.write(reinterpret_cast<const char*>(header), sizeof header);
  out.write(static_cast<const char*>(points.data_ptr()), static_cast<std::streamsize>(points.nbytes()));
  out.write(static_cast<const char*>(boxes.data_ptr()), static_cast<std::streamsize>(boxes.nbytes()));
  if (!out) throw std::runtime_error(path + ": write failed");
}

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(p / 100.0 * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

}  // namespace

int main(int argc, char** argv) try {
  const Args args = parse(argc, argv);
  const model::DetectorConfig config = model::load_detector_config(args.model);
  const data::synth::SynthConfig synth = data::synth::load_synth_config(args.benchmark);
  data::synth::FrameSynthesizer synthesizer(synth.domain(args.domain));
  std::vector<data::Frame> frames;
  std::int64_t total_points = 0;
  for (int i = 0; i < args.batch_size; ++i) {
    data::Frame f = synthesizer.generate("train", i);
    augment::normalize_intensity(f);
    total_points += f.points.size();
    frames.push_back(std::move(f));
  }
  const model::DetectionBatch host_batch = model::make_detection_batch(frames, config.class_names());
  if (!args.write_batch.empty()) write_batch_file(args.write_batch, host_batch);

  const bool cuda = !args.cpu && torch::cuda::is_available();
  const c10::Device device = cuda ? c10::Device(c10::kCUDA, 0) : c10::Device(c10::kCPU);
  const model::DetectionBatch batch = model::to_device(host_batch, device);
  model::CenterPoint net(config);
  net->to(device);
  net->train();
  model::OneCycleOptimizer optimizer(*net, config.optimizer, args.warmup + args.steps);
  model::TrainStepOptions options;
  options.bf16_autocast = args.bf16;

  std::vector<double> ms;
  double loss = 0;
  for (int s = 0; s < args.warmup + args.steps; ++s) {
    if (cuda) torch::cuda::synchronize();
    const auto t0 = std::chrono::steady_clock::now();
    const model::TrainStepResult r = model::train_step(*net, optimizer, batch, options);
    loss = r.loss.total.item<double>();  // synchronises
    if (cuda) torch::cuda::synchronize();
    const double dt = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (s >= args.warmup) ms.push_back(dt);
  }
  double mean = 0;
  for (double v : ms) mean += v;
  mean /= static_cast<double>(ms.size());
  std::printf(
      "{\"impl\": \"toda-libtorch\", \"device\": \"%s\", \"bf16\": %s, \"batch_size\": %d, \"points\": %lld, "
      "\"steps\": %d, \"step_ms_p50\": %.3f, \"step_ms_p99\": %.3f, \"samples_per_s\": %.3f, \"final_loss\": %.5f}\n",
      cuda ? "cuda" : "cpu", (cuda && args.bf16) ? "true" : "false", args.batch_size,
      static_cast<long long>(total_points), args.steps, percentile(ms, 50), percentile(ms, 99),
      args.batch_size / (mean / 1e3), loss);
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "train_step_bench: %s\n", e.what());
  return 1;
}
