// allreduce_bench: the data-parallel collectives of issue 8, measured in one
// run of W ranks over Gloo (CPU) or NCCL (one GPU per rank, cuda:<rank>):
//   (a) plain: a single all-reduce of one float32 buffer (1 GiB on NCCL,
//       16 MiB on Gloo by default); median of --iters after --warmup;
//   (b) bucketed: the CenterPoint detector's real gradients through
//       worker::GradientBuckets, (b1) the exposed wait after a real backward
//       of a train step on per-rank data, (b2) the bucket all-reduce
//       throughput after a backward that costs nothing (every parameter's
//       gradient is produced at once, so the time is the collectives');
//   (c) after --steps optimizer steps on different per-rank data, every
//       rank's parameters must be bit-identical (a hash of their bytes,
//       rank 0's broadcast and compared on every rank): PASS / FAIL.
// Bus bandwidth follows nccl-tests: busbw = bytes / time * 2 (W - 1) / W.
//
//   allreduce_bench [--world-size W] [--backend gloo|nccl] [--bytes N] [--iters 10] [--warmup 3]
//       [--steps 3] [--batch-size 1] [--model configs/models/centerpoint_pillar_nuscenes.yaml]
//       [--benchmark configs/benchmarks/synthetic_waymo_to_nuscenes.yaml]
// Without --rank it is the launcher: it picks a free loopback port and starts
// W copies of itself (--rank r --port P), with NVLink multicast off in every
// rank's environment (NCCL_NVLS_ENABLE=0, TORCH_SYMM_MEM_DISABLE_MULTICAST=1,
// NVSHMEM_DISABLE_NVLS=1); nothing here creates multicast objects. Rank 0
// prints one table line per measurement and a JSON line (prefix "JSON ").
// Exit status: 0 when every rank passed, 1 otherwise.
#include <ATen/ops/cat.h>
#include <ATen/ops/ones.h>
#include <ATen/ops/tensor.h>
#include <ATen/ops/zeros.h>
#include <c10/cuda/CUDAFunctions.h>
#include <netinet/in.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <torch/cuda.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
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
#include "worker/gradient_buckets.h"
#include "worker/process_group.h"

extern char** environ;

using namespace toda;

namespace {

struct Args {
  int rank = -1;  // -1: launcher
  int world_size = 1;
  int port = 0;
  std::string backend = "gloo";
  std::int64_t bytes = -1;  // -1: the backend's default
  int iters = 10;
  int warmup = 3;
  int steps = 3;
  int batch_size = 1;
  std::string model = "configs/models/centerpoint_pillar_nuscenes.yaml";
  std::string benchmark = "configs/benchmarks/synthetic_waymo_to_nuscenes.yaml";
};

Args parse(int argc, char** argv) {
  Args a;
  CLI::App app{"allreduce_bench: data-parallel collectives over Gloo or NCCL", "allreduce_bench"};
  app.add_option("--rank", a.rank, "this process's rank (set by the launcher)");
  app.add_option("--world-size", a.world_size, "ranks to launch");
  app.add_option("--port", a.port, "the rendezvous port (set by the launcher)");
  app.add_option("--backend", a.backend, "gloo | nccl");
  app.add_option("--bytes", a.bytes, "plain all-reduce size (default: 1 GiB on NCCL, 16 MiB on Gloo)");
  app.add_option("--iters", a.iters, "timed iterations");
  app.add_option("--warmup", a.warmup, "untimed iterations first");
  app.add_option("--steps", a.steps, "optimizer steps before the parameter check");
  app.add_option("--batch-size", a.batch_size, "frames per rank and step");
  toda::bench::add_scan_options(app, a.model, a.benchmark);
  toda::bench::parse_bench_args(app, argc, argv);
  worker::parse_collective_backend(a.backend);  // throws on a bad name
  if (a.world_size < 1 || a.world_size > 64) throw std::invalid_argument("--world-size must be in [1, 64]");
  if (a.rank >= a.world_size) throw std::invalid_argument("--rank must be in [0, world size)");
  if (a.iters < 1 || a.warmup < 0 || a.steps < 1 || a.batch_size < 1)
    throw std::invalid_argument("--iters, --steps and --batch-size must be >= 1, --warmup >= 0");
  if (a.bytes == -1) a.bytes = a.backend == "nccl" ? (std::int64_t{1} << 30) : (std::int64_t{16} << 20);
  if (a.bytes < 4 || a.bytes % 4 != 0) throw std::invalid_argument("--bytes must be a positive multiple of 4");
  if (a.rank >= 0 && (a.port < 1 || a.port > 65535)) throw std::invalid_argument("--port must be in [1, 65535]");
  return a;
}

void multicast_off() {
  setenv("NCCL_NVLS_ENABLE", "0", 1);
  setenv("TORCH_SYMM_MEM_DISABLE_MULTICAST", "1", 1);
  setenv("NVSHMEM_DISABLE_NVLS", "1", 1);
}

int free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw std::runtime_error("socket() failed");
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  socklen_t len = sizeof addr;
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
    close(fd);
    throw std::runtime_error("could not find a free loopback port");
  }
  const int port = ntohs(addr.sin_port);
  close(fd);
  return port;
}

// Starts W ranks of this executable and waits for them all.
int launch(int argc, char** argv, const Args& a) {
  multicast_off();
  const int port = free_port();
  std::vector<pid_t> pids;
  for (int r = 0; r < a.world_size; ++r) {
    std::vector<std::string> args{"/proc/self/exe"};
    for (int i = 1; i < argc; ++i) args.emplace_back(argv[i]);
    args.insert(args.end(), {"--rank", std::to_string(r), "--port", std::to_string(port)});
    std::vector<char*> cargv;
    for (auto& s : args) cargv.push_back(s.data());
    cargv.push_back(nullptr);
    pid_t pid = 0;
    if (posix_spawn(&pid, "/proc/self/exe", nullptr, nullptr, cargv.data(), environ) != 0)
      throw std::runtime_error("could not start rank " + std::to_string(r));
    pids.push_back(pid);
  }
  int failed = 0;
  for (std::size_t r = 0; r < pids.size(); ++r) {
    int status = 0;
    waitpid(pids[r], &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      std::fprintf(stderr, "allreduce_bench: rank %zu failed (status %d)\n", r, status);
      ++failed;
    }
  }
  return failed == 0 ? 0 : 1;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double busbw(double bytes, double seconds, int world) {
  return seconds > 0 ? bytes / seconds * 2.0 * (world - 1) / world / 1e9 : 0.0;
}

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// FNV-1a over the bytes of every parameter, in order.
std::uint64_t parameter_hash(const std::vector<at::Tensor>& params) {
  std::uint64_t h = 1469598103934665603ull;
  for (const auto& p : params) {
    const at::Tensor c = p.detach().to(at::kCPU).contiguous();
    const auto* b = static_cast<const unsigned char*>(c.data_ptr());
    for (std::size_t i = 0, n = c.nbytes(); i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  }
  return h;
}

int run_rank(const Args& a) {
  multicast_off();
  const auto backend = worker::parse_collective_backend(a.backend);
  const bool cuda = backend == worker::CollectiveBackend::kNccl;
  if (cuda && (!torch::cuda::is_available() || static_cast<int>(torch::cuda::device_count()) <= a.rank))
    throw std::invalid_argument("nccl needs one visible GPU per rank (rank " + std::to_string(a.rank) + ")");
  const c10::Device device = cuda ? c10::Device(c10::kCUDA, static_cast<c10::DeviceIndex>(a.rank)) : c10::Device(c10::kCPU);
  if (cuda) c10::cuda::set_device(static_cast<c10::DeviceIndex>(a.rank));  // cuda:<rank> is this rank's current GPU
  auto sync = [&] {
    if (cuda) torch::cuda::synchronize(a.rank);
  };
  worker::RendezvousSpec spec;
  spec.port = a.port;
  spec.prefix = "allreduce_bench/";
  spec.rank = a.rank;
  spec.world_size = a.world_size;
  spec.timeout = std::chrono::milliseconds(300000);
  auto group = worker::ProcessGroup::join(spec, backend, cuda ? a.rank : -1);
  const int W = a.world_size;

  // (a) plain all-reduce.
  at::Tensor buffer = at::ones({a.bytes / 4}, at::TensorOptions().dtype(at::kFloat).device(device));
  std::vector<double> plain;
  for (int i = 0; i < a.warmup + a.iters; ++i) {
    group->barrier();
    sync();
    const auto t0 = Clock::now();
    group->all_reduce_sum({buffer});
    sync();
    if (i >= a.warmup) plain.push_back(since(t0));
  }
  const double plain_s = median(plain);

  // (b) the detector's gradients through GradientBuckets.
  const model::DetectorConfig config = model::load_detector_config(a.model);
  const data::synth::SynthConfig synth = data::synth::load_synth_config(a.benchmark);
  data::synth::FrameSynthesizer synthesizer(synth.domain("target"));
  std::vector<data::Frame> frames;
  for (int i = 0; i < a.batch_size; ++i) {  // this rank's share: different scans on every rank
    data::Frame f = synthesizer.generate("train", a.rank * a.batch_size + i);
    augment::normalize_intensity(f);
    frames.push_back(std::move(f));
  }
  const model::DetectionBatch batch = model::to_device(model::make_detection_batch(frames, config.class_names()), device);
  model::CenterPoint net(config);
  net->to(device);
  net->train();
  std::vector<at::Tensor> params = net->parameters();
  {  // the same start on every rank, as the trainer's common checkpoint gives: rank 0's weights
    at::NoGradGuard no_grad;
    std::vector<at::Tensor> flat_parts;
    for (const auto& p : params) flat_parts.push_back(p.detach().reshape({-1}));
    at::Tensor flat = at::cat(flat_parts);
    group->broadcast({flat}, 0);
    std::int64_t offset = 0;
    for (auto& p : params) {
      p.detach().copy_(flat.narrow(0, offset, p.numel()).view_as(p));
      offset += p.numel();
    }
  }
  model::OneCycleOptimizer optimizer(*net, config.optimizer, a.steps + 1);
  worker::GradientBuckets buckets(params, *group);
  model::TrainStepOptions options;
  options.after_backward = [&] { buckets.wait(); };
  std::vector<double> step_s, exposed_s;
  std::int64_t grad_bytes = 0;
  for (int s = 0; s < a.steps + 1; ++s) {  // step 0 is the warm-up
    group->barrier();
    sync();
    const auto t0 = Clock::now();
    const model::TrainStepResult r = model::train_step(*net, optimizer, batch, options);
    (void)r.loss.total.item<double>();
    sync();
    if (s > 0) {
      step_s.push_back(since(t0));
      exposed_s.push_back(buckets.last_step().wait_seconds);
    }
    grad_bytes = buckets.last_step().bytes;
  }
  const int n_buckets = static_cast<int>(buckets.layout().size());

  // (c) bit-identical parameters (before the throughput probe touches .grad).
  const std::uint64_t mine = parameter_hash(params);
  at::Tensor reference = at::tensor({static_cast<std::int64_t>(mine)}, at::kLong).to(device);
  group->broadcast({reference}, 0);
  const auto theirs = static_cast<std::uint64_t>(reference.to(at::kCPU).item<std::int64_t>());
  at::Tensor mismatches = at::tensor({static_cast<std::int64_t>(mine != theirs)}, at::kLong).to(device);
  group->all_reduce_sum({mismatches});
  const std::int64_t ranks_differing = mismatches.to(at::kCPU).item<std::int64_t>();
  const bool pass = ranks_differing == 0;

  // (b2) bucket throughput: a backward whose cost is nil, so wait() exposes the collectives.
  std::vector<double> bucketed, bucketed_wait;
  for (int i = 0; i < a.warmup + a.iters; ++i) {
    for (auto& p : params) p.mutable_grad() = at::Tensor();
    at::Tensor loss = at::zeros({}, at::TensorOptions().dtype(at::kFloat).device(device));
    for (const auto& p : params) loss = loss + p.sum();
    group->barrier();
    sync();
    const auto t0 = Clock::now();
    loss.backward();
    buckets.wait();
    sync();
    if (i >= a.warmup) {
      bucketed.push_back(since(t0));
      bucketed_wait.push_back(buckets.last_step().wait_seconds);
    }
  }
  const double bucketed_s = median(bucketed), bucketed_wait_s = median(bucketed_wait);

  if (a.rank == 0) {
    const double step_med = median(step_s), exposed_med = median(exposed_s);
    const double gb = static_cast<double>(a.bytes);
    std::printf("| %-8s | %-5s | %2d | %10.1f MiB | %9.3f ms | algbw %7.2f GB/s | busbw %7.2f GB/s |\n", "plain",
                a.backend.c_str(), W, gb / (1 << 20), plain_s * 1e3, gb / plain_s / 1e9, busbw(gb, plain_s, W));
    std::printf("| %-8s | %-5s | %2d | %10.1f MiB | %9.3f ms | algbw %7.2f GB/s | busbw %7.2f GB/s | %d buckets, "
                "%.3f ms in wait() |\n",
                "bucketed", a.backend.c_str(), W, grad_bytes / double(1 << 20), bucketed_s * 1e3,
                grad_bytes / bucketed_s / 1e9, busbw(static_cast<double>(grad_bytes), bucketed_s, W), n_buckets,
                bucketed_wait_s * 1e3);
    std::printf("| %-8s | %-5s | %2d | batch %d/rank | step %9.3f ms | exposed all-reduce %8.3f ms (%.1f %%) |\n",
                "train", a.backend.c_str(), W, a.batch_size, step_med * 1e3, exposed_med * 1e3,
                100.0 * exposed_med / step_med);
    std::printf("| %-8s | %-5s | %2d | %zu parameters after %d steps | %s |\n", "identity", a.backend.c_str(), W,
                params.size(), a.steps, pass ? "PASS" : "FAIL");
    std::printf(
        "JSON {\"bench\": \"allreduce\", \"backend\": \"%s\", \"world_size\": %d, \"plain_bytes\": %lld, "
        "\"plain_ms\": %.4f, \"plain_busbw_gbps\": %.3f, \"grad_bytes\": %lld, \"buckets\": %d, "
        "\"bucketed_ms\": %.4f, \"bucketed_wait_ms\": %.4f, \"bucketed_busbw_gbps\": %.3f, \"batch_per_rank\": %d, \"step_ms\": %.4f, "
        "\"exposed_allreduce_ms\": %.4f, \"steps\": %d, \"parameters_identical\": %s}\n",
        a.backend.c_str(), W, static_cast<long long>(a.bytes), plain_s * 1e3, busbw(gb, plain_s, W),
        static_cast<long long>(grad_bytes), n_buckets, bucketed_s * 1e3, bucketed_wait_s * 1e3,
        busbw(static_cast<double>(grad_bytes), bucketed_s, W), a.batch_size, step_med * 1e3, exposed_med * 1e3,
        a.steps, pass ? "true" : "false");
    std::fflush(stdout);
  }
  group->barrier();
  return pass ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) try {
  const Args args = parse(argc, argv);
  return args.rank < 0 ? launch(argc, argv, args) : run_rank(args);
} catch (const std::exception& e) {
  std::fprintf(stderr, "allreduce_bench: %s\n", e.what());
  return 2;
}
