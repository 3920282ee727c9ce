// inference_latency_bench: per-frame latency of the CenterPoint-pillar
// detector at batch 1, from a scan's points in host memory to its boxes after
// NMS on the host, the way `toda detect` runs each batch
// (worker/stages/detector_evaluation.cpp's predict_frames:
// model::make_detection_batch, then model::predict_boxes, which copies the
// points to the device, runs the forward pass in eval mode without
// gradients, under bf16 autocast on CUDA when asked, decodes with
// model::decode_detections (top-K, score and range filter, rotated NMS) and
// copies the boxes back as Box3D).
//
//   ./build/bench/inference_latency_bench [--model configs/models/centerpoint_pillar_nuscenes.yaml]
//       [--device cpu|cuda] [--frames 200] [--warmup 20] [--bf16|--no-bf16] [--checkpoint model.pt]
//       [--score-threshold 0.1] [--scans 8] [--scan auto|nuscenes|waymo] [--no-breakdown]
//
// Two passes over the same pre-generated scans (synthetic, from
// bench/augment/bench_scans.h: nuScenes-size for a nuScenes model, Waymo-size
// for a Waymo one; preprocessed as `toda detect` loads frames: non-finite
// points dropped, intensity normalised, cropped to the model's range):
//  1. end to end: make_detection_batch + predict_boxes per frame, timed on
//     the host clock with no synchronisation inside (the boxes' copy to the
//     host ends each frame); p50 / p99 over --frames frames after --warmup.
//     The pass holds a Bf16CastCacheScope, as predict_frames does over a
//     split, so the weights are cast to bf16 once; in bf16 a second pass
//     without it (every frame re-casts every weight, as before) gives the
//     ratio of the two in the same run ("e2e_recast_ms_*");
//  2. the breakdown: the same work split into its phases, with the device
//     synchronised (torch::cuda::synchronize) before and after every phase,
//     so each phase's time is its own (the sum is higher than the end-to-end
//     time: the syncs stop the host from running ahead). The breakdown calls
//     the model's public pieces (assign_pillars, pillar_point_features, the
//     PFN layers, scatter_to_bev, backbone_2d, dense_head, top_candidates,
//     rotated_nms, to_boxes), the steps of predict_boxes; it checks
//     on every frame that it finds the same boxes as predict_boxes.
// With random weights (no --checkpoint) the scores sit near the heatmap's
// prior (sigmoid(-2.19) = 0.1), so the number of boxes reaching NMS, and
// with it NMS's cost, depends on --score-threshold; the output gives the
// candidates and boxes per frame.
//
// Prints one JSON line on stdout and a table on stderr.
#include <ATen/ops/cat.h>
#include <c10/core/GradMode.h>
#include <torch/cuda.h>
#include <torch/nn/modules/container/modulelist.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "augment/intensity_normalization.h"
#include "augment/range_crop.h"
#include "bench/augment/bench_scans.h"
#include "bench/bench_cli.h"
#include "model/bev_scatter.h"
#include "model/bf16_autocast.h"
#include "model/box_candidates.h"
#include "model/box_decoding.h"
#include "model/centerpoint.h"
#include "model/checkpoint.h"
#include "model/detection_batch.h"
#include "model/detection_loss.h"
#include "model/detector_config.h"
#include "model/detector_training.h"
#include "model/pillar_encoder.h"
#include "model/rotated_nms.h"

using namespace toda;

namespace {

struct Args {
  std::string model = "configs/models/centerpoint_pillar_nuscenes.yaml";
  std::string benchmark_root = ".";
  std::string scan = "auto";
  std::string device;  // empty: cuda when available
  std::string checkpoint;
  int frames = 200;
  int warmup = 20;
  int scans = 8;
  bool bf16 = true;
  bool breakdown = true;
  double score_threshold = std::numeric_limits<double>::quiet_NaN();
};

Args parse(int argc, char** argv) {
  Args a;
  CLI::App app{"inference_latency_bench: per-frame latency of the pillar detector at batch 1",
               "inference_latency_bench"};
  app.add_option("--model", a.model, "detector config");
  app.add_option("--root", a.benchmark_root,
                 "repository root (its configs/benchmarks/synthetic_waymo_to_nuscenes.yaml gives the scans)");
  app.add_option("--scan", a.scan, "scan size: auto (from the model's name), nuscenes or waymo")
      ->check(CLI::IsMember({"auto", "nuscenes", "waymo"}));
  app.add_option("--device", a.device, "cpu or cuda (default: cuda when available)")
      ->check(CLI::IsMember({"cpu", "cuda"}));
  app.add_option("--checkpoint", a.checkpoint, "trained weights (.pt); random initialisation otherwise");
  app.add_option("--frames", a.frames, "timed frames per pass");
  app.add_option("--warmup", a.warmup, "untimed frames before each pass");
  app.add_option("--scans", a.scans, "distinct scans, cycled through");
  app.add_flag("--bf16,!--no-bf16", a.bf16, "bf16 autocast on the GPU (the default, as toda detect on CUDA) or fp32");
  app.add_flag("!--no-breakdown", a.breakdown, "skip the per-phase pass");
  app.add_option("--score-threshold", a.score_threshold, "override post_process.score_threshold");
  toda::bench::parse_bench_args(app, argc, argv);
  if (a.frames < 1 || a.warmup < 0 || a.scans < 1) throw std::invalid_argument("bad counts");
  return a;
}


using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// The phases of the breakdown, in order.
enum Phase { kPack, kH2D, kVoxelize, kPointFeatures, kPfn, kScatter, kBackbone, kHead, kDecode, kNms, kD2H, kPhases };
const char* const kPhaseNames[kPhases] = {"pack",   "h2d",      "voxelize", "point_features",
                                          "pfn",    "scatter",  "backbone", "head",
                                          "decode", "nms",      "d2h"};
const char* const kPhaseText[kPhases] = {
    "host batch (make_detection_batch)",
    "host-to-device copy of the points",
    "range filter + pillar ids (assign_pillars)",
    "per-point pillar features",
    "pillar feature net (PFN layers)",
    "BEV scatter",
    "2D backbone",
    "center head",
    "decoding (top-K, boxes, filter)",
    "rotated NMS",
    "device-to-host of the boxes (to_boxes)",
};

struct BreakdownFrame {
  double ms[kPhases] = {};
  std::int64_t pillars = 0, candidates = 0;
  std::vector<data::Box3D> boxes;
};

// One frame split into phases; `sync` before and after each.
BreakdownFrame run_phases(model::CenterPointImpl& net, const std::vector<data::Frame>& one_frame,
                          const std::vector<std::string>& class_names, bool cuda, bool bf16) {
  const auto sync = [cuda] {
    if (cuda) torch::cuda::synchronize();
  };
  BreakdownFrame out;
  const model::DetectorConfig& config = net.config();
  const c10::NoGradGuard no_grad;
  Clock::time_point t;
  const auto start = [&] {
    sync();
    t = Clock::now();
  };
  const auto stop = [&](Phase p) {
    sync();
    out.ms[p] = ms_since(t);
  };

  start();
  const model::DetectionBatch batch = model::make_detection_batch(one_frame, class_names);
  stop(kPack);

  start();
  const at::Tensor points = batch.points.to(net.device());
  stop(kH2D);

  model::HeadOutput head;
  {
    const model::Bf16Autocast autocast(bf16, net.device());
    // PillarEncoderImpl::forward, piece by piece.
    const auto pfn = net.vfe->named_children()["pfn_layers"]->as<torch::nn::ModuleList>();
    if (pfn == nullptr) throw std::runtime_error("the pillar encoder has no pfn_layers ModuleList");
    const at::Tensor weight = pfn->ptr(0)->parameters().front();
    start();
    const at::Tensor pts = points.to(weight.device(), weight.scalar_type());
    const model::PillarAssignment pillars =
        model::assign_pillars(pts, config.point_cloud_range, config.encoder.pillar_size, net.grid_size());
    stop(kVoxelize);
    out.pillars = pillars.num_pillars();
    if (pillars.num_points() == 0) throw std::runtime_error("a scan with no point in the model's range");

    start();
    at::Tensor x = model::pillar_point_features(pts, pillars, config.point_cloud_range, config.encoder.pillar_size,
                                                config.encoder.use_absolute_xyz);
    stop(kPointFeatures);

    start();
    for (std::size_t i = 0; i < pfn->size(); ++i)
      x = pfn->ptr<model::PfnLayerImpl>(i)->forward(x, pillars.inverse, pillars.num_pillars());
    stop(kPfn);

    start();
    const at::Tensor bev = model::scatter_to_bev(x, pillars.coords, batch.batch_size, net.grid_size());
    stop(kScatter);

    start();
    const at::Tensor features = net.backbone_2d->forward(bev);
    stop(kBackbone);

    start();
    head = net.dense_head->forward(features);
    stop(kHead);
  }

  // decode_detections, with the NMS timed apart (batch 1: frame 0).
  const model::PostProcessConfig& post = config.post_process;
  const model::HeadGrid grid = net.head_grid();
  const std::vector<int> classes = net.classes_per_task();
  std::vector<at::Tensor> task_boxes, task_scores, task_labels;
  int first_label = 0;
  for (std::size_t task = 0; task < head.size(); ++task) {
    start();
    const model::TaskCandidates c = model::top_candidates(head[task], first_label, grid, post);
    const at::Tensor selected = c.valid[0].nonzero().squeeze(1);
    const at::Tensor frame_boxes = c.boxes[0].index_select(0, selected);
    const at::Tensor frame_scores = c.scores[0].index_select(0, selected);
    const at::Tensor frame_labels = c.labels[0].index_select(0, selected);
    stop(kDecode);
    out.candidates += selected.size(0);
    start();
    const at::Tensor keep = model::rotated_nms(frame_boxes, frame_scores, post.nms_iou_threshold, post.max_post_nms);
    task_boxes.push_back(frame_boxes.index_select(0, keep));
    task_scores.push_back(frame_scores.index_select(0, keep));
    task_labels.push_back(frame_labels.index_select(0, keep));
    stop(kNms);
    first_label += classes[task];
  }
  start();
  std::vector<model::FrameDetections> detections(1);
  detections[0].boxes = at::cat(task_boxes, 0);
  detections[0].scores = at::cat(task_scores, 0);
  detections[0].labels = at::cat(task_labels, 0);
  out.boxes = std::move(model::to_boxes(detections, class_names).front());
  stop(kD2H);
  return out;
}

bool same_boxes(const std::vector<data::Box3D>& a, const std::vector<data::Box3D>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if ((a[i].center - b[i].center).norm() > 1e-3 || (a[i].size - b[i].size).norm() > 1e-3 ||
        std::abs(a[i].score - b[i].score) > 1e-4 || a[i].label != b[i].label)
      return false;
  }
  return true;
}

double mean_of(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / static_cast<double>(v.size());
}

}  // namespace

int main(int argc, char** argv) try {
  const Args args = parse(argc, argv);
  model::DetectorConfig config = model::load_detector_config(args.model);
  if (!std::isnan(args.score_threshold)) config.post_process.score_threshold = args.score_threshold;
  const bool cuda = args.device.empty() ? torch::cuda::is_available() : args.device == "cuda";
  if (cuda && !torch::cuda::is_available()) throw std::invalid_argument("--device cuda: CUDA is not available");
  const bool bf16 = cuda && args.bf16;  // toda's autocast is CUDA-only; the CPU runs fp32
  const c10::Device device = cuda ? c10::Device(c10::kCUDA, 0) : c10::Device(c10::kCPU);

  // The scans, preprocessed as `toda detect` loads frames (frame_dataset.cpp).
  const bool waymo = args.scan == "waymo" || (args.scan == "auto" && config.name.find("waymo") != std::string::npos);
  const toda::bench::ScanSize size = waymo ? toda::bench::ScanSize::kWaymo : toda::bench::ScanSize::kNuScenes;
  std::vector<data::Frame> scans = toda::bench::bench_scans(toda::bench::bench_domain(args.benchmark_root, size),
                                                            args.scans);
  augment::PointCloudRange crop;
  const auto& r = config.point_cloud_range;
  crop.min = Eigen::Vector3d(r[0], r[1], r[2]);
  crop.max = Eigen::Vector3d(r[3], r[4], r[5]);
  std::vector<std::vector<data::Frame>> inputs;  // one single-frame batch per scan
  double points_per_frame = 0;
  for (data::Frame& f : scans) {
    f.points.drop_non_finite();
    augment::normalize_intensity(f);
    inputs.push_back({augment::crop_to_range(f, crop)});
    points_per_frame += static_cast<double>(inputs.back()[0].points.size()) / static_cast<double>(scans.size());
  }

  model::CenterPoint net(config);
  if (!args.checkpoint.empty()) model::load_checkpoint(args.checkpoint, *net, nullptr, config.name);
  net->to(device);
  net->eval();
  const std::vector<std::string> class_names = config.class_names();
  const auto input_of = [&](int i) -> const std::vector<data::Frame>& {
    return inputs[static_cast<std::size_t>(i) % inputs.size()];
  };

  // Pass 1: end to end, what predict_frames does per batch, no sync inside;
  // with the weights cast once for the pass (cast_once) or per frame.
  std::vector<double> boxes_per_frame;
  std::vector<std::vector<data::Box3D>> reference(inputs.size());
  int recast_mismatches = 0;
  const auto end_to_end = [&](bool cast_once, bool keep_reference) {
    std::vector<double> ms;
    const model::Bf16CastCacheScope cast_cache(bf16 && cast_once, net->device());
    for (int i = 0; i < args.warmup + args.frames; ++i) {
      if (cuda) torch::cuda::synchronize();
      const auto t0 = Clock::now();
      const model::DetectionBatch batch = model::make_detection_batch(input_of(i), class_names);
      std::vector<std::vector<data::Box3D>> boxes = model::predict_boxes(*net, batch, bf16);
      const double dt = ms_since(t0);
      if (i < args.warmup) continue;
      ms.push_back(dt);
      std::vector<data::Box3D>& ref = reference[static_cast<std::size_t>(i) % inputs.size()];
      if (keep_reference) {
        boxes_per_frame.push_back(static_cast<double>(boxes[0].size()));
        ref = std::move(boxes[0]);
      } else if (!same_boxes(boxes[0], ref)) {
        ++recast_mismatches;
      }
    }
    return ms;
  };
  const std::vector<double> e2e_ms = end_to_end(true, true);
  const std::vector<double> e2e_recast_ms = bf16 ? end_to_end(false, false) : std::vector<double>{};

  // Pass 2: the breakdown, synchronised between phases.
  std::vector<double> phase_ms[kPhases];
  std::vector<double> pillars, candidates, breakdown_total;
  int mismatches = 0;
  if (args.breakdown) {
    const model::Bf16CastCacheScope cast_cache(bf16, net->device());  // as pass 1
    for (int i = 0; i < args.warmup + args.frames; ++i) {
      BreakdownFrame f = run_phases(*net, input_of(i), class_names, cuda, bf16);
      if (i < args.warmup) continue;
      double total = 0;
      for (int p = 0; p < kPhases; ++p) {
        phase_ms[p].push_back(f.ms[p]);
        total += f.ms[p];
      }
      breakdown_total.push_back(total);
      pillars.push_back(static_cast<double>(f.pillars));
      candidates.push_back(static_cast<double>(f.candidates));
      // Pass 1 timed the same frame indices, so every scan here has its boxes.
      if (!same_boxes(f.boxes, reference[static_cast<std::size_t>(i) % inputs.size()])) ++mismatches;
    }
  }

  const auto pct = [](const std::vector<double>& v, double q) { return toda::bench::percentile(v, q); };
  const double e2e_p50 = pct(e2e_ms, 0.5), e2e_p99 = pct(e2e_ms, 0.99);
  std::string json;
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "{\"impl\": \"toda-libtorch\", \"bench\": \"inference_latency\", \"model\": \"%s\", \"device\": "
                "\"%s\", \"bf16\": %s, \"batch_size\": 1, \"weights\": \"%s\", \"score_threshold\": %g, "
                "\"scan\": \"%s\", \"scans\": %d, \"points_per_frame\": %.0f, \"frames\": %d, \"warmup\": %d, "
                "\"threads\": %d, ",
                config.name.c_str(), cuda ? "cuda" : "cpu", bf16 ? "true" : "false",
                args.checkpoint.empty() ? "random" : "checkpoint", config.post_process.score_threshold,
                toda::bench::to_string(size), args.scans, points_per_frame, args.frames, args.warmup,
                at::get_num_threads());
  json += buf;
  std::snprintf(buf, sizeof buf,
                "\"e2e_ms_p50\": %.3f, \"e2e_ms_p99\": %.3f, \"e2e_ms_mean\": %.3f, \"frames_per_s\": %.2f, "
                "\"boxes_per_frame\": %.2f, \"boxes_per_frame_max\": %.0f",
                e2e_p50, e2e_p99, mean_of(e2e_ms), 1e3 / mean_of(e2e_ms), mean_of(boxes_per_frame),
                *std::max_element(boxes_per_frame.begin(), boxes_per_frame.end()));
  json += buf;
  if (!e2e_recast_ms.empty()) {
    std::snprintf(buf, sizeof buf,
                  ", \"e2e_recast_ms_p50\": %.3f, \"e2e_recast_ms_p99\": %.3f, \"cast_once_speedup_p50\": %.3f, "
                  "\"recast_boxes_mismatch\": %d",
                  pct(e2e_recast_ms, 0.5), pct(e2e_recast_ms, 0.99), pct(e2e_recast_ms, 0.5) / e2e_p50,
                  recast_mismatches);
    json += buf;
  }
  if (args.breakdown) {
    std::snprintf(buf, sizeof buf,
                  ", \"breakdown_synced\": true, \"breakdown_sum_ms_p50\": %.3f, \"pillars_per_frame\": %.0f, "
                  "\"nms_candidates_per_frame\": %.1f, \"breakdown_boxes_mismatch\": %d, \"phases_ms_p50\": {",
                  pct(breakdown_total, 0.5), mean_of(pillars), mean_of(candidates), mismatches);
    json += buf;
    for (int p = 0; p < kPhases; ++p) {
      std::snprintf(buf, sizeof buf, "%s\"%s\": %.3f", p ? ", " : "", kPhaseNames[p], pct(phase_ms[p], 0.5));
      json += buf;
    }
    json += "}, \"phases_ms_p99\": {";
    for (int p = 0; p < kPhases; ++p) {
      std::snprintf(buf, sizeof buf, "%s\"%s\": %.3f", p ? ", " : "", kPhaseNames[p], pct(phase_ms[p], 0.99));
      json += buf;
    }
    json += "}";
  }
  json += "}\n";
  std::fputs(json.c_str(), stdout);
  std::fflush(stdout);

  std::fprintf(stderr, "%s on %s, %s, batch 1, %s weights, score threshold %g, %s scans (%.0f points after the crop)\n",
               config.name.c_str(), cuda ? "cuda" : "cpu", bf16 ? "bf16 autocast" : "fp32",
               args.checkpoint.empty() ? "random" : "trained", config.post_process.score_threshold,
               toda::bench::to_string(size), points_per_frame);
  std::fprintf(stderr, "end to end (no sync inside), %d frames: p50 %.3f ms  p99 %.3f ms  (%.1f frames/s), %.1f boxes/frame\n",
               args.frames, e2e_p50, e2e_p99, 1e3 / mean_of(e2e_ms), mean_of(boxes_per_frame));
  if (!e2e_recast_ms.empty())
    std::fprintf(stderr,
                 "  weights re-cast every frame (no cast cache): p50 %.3f ms  p99 %.3f ms; cast once is %.2fx; boxes "
                 "differ on %d frame(s)\n",
                 pct(e2e_recast_ms, 0.5), pct(e2e_recast_ms, 0.99), pct(e2e_recast_ms, 0.5) / e2e_p50,
                 recast_mismatches);
  if (args.breakdown) {
    std::fprintf(stderr, "breakdown (device synchronised around every phase, separate pass):\n");
    std::fprintf(stderr, "  %-42s %10s %10s\n", "phase", "p50 ms", "p99 ms");
    for (int p = 0; p < kPhases; ++p)
      std::fprintf(stderr, "  %-42s %10.3f %10.3f\n", kPhaseText[p], pct(phase_ms[p], 0.5), pct(phase_ms[p], 0.99));
    std::fprintf(stderr, "  %-42s %10.3f %10.3f\n", "sum (synchronised)", pct(breakdown_total, 0.5),
                 pct(breakdown_total, 0.99));
    std::fprintf(stderr, "  %.0f pillars/frame, %.1f NMS candidates/frame; breakdown boxes differ from predict_boxes on %d frame(s)\n",
                 mean_of(pillars), mean_of(candidates), mismatches);
  }
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "inference_latency_bench: %s\n", e.what());
  return 1;
}
