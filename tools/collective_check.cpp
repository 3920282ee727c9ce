// toda-collective-check: joins a process group through toda's own code path
// (worker/process_group) and verifies all-reduce and broadcast results.
//
//   toda-collective-check --backend gloo --rank 0 --world-size 2 --port 29555
//
// Each rank r contributes (r + 1) * [0, 1, ..., n-1] in several tensors; the
// sum must be world*(world+1)/2 * [0, ..., n-1] exactly. Exit code 0 when
// every check passes, 1 on a wrong result, 2 on an error, 3 when the wait
// was interrupted (CollectiveInterrupted).
//
// Hang drills: --stall makes this rank join and then take no part (a
// stopped peer: it sleeps for --timeout + 5 s); --interrupt-after-ms N sets
// the group's interrupt to turn true N ms after the start, as the
// coordinator's abort does for a trainer. An interrupted rank exits at
// once (std::_Exit: its wedged group is never torn down).
#include <ATen/ops/arange.h>
#include <ATen/ops/equal.h>
#include <ATen/ops/full.h>
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdlib>
#include <thread>

#include "worker/process_group.h"

int main(int argc, char** argv) {
  CLI::App app{"Verify c10d collectives through toda's process group"};
  toda::worker::RendezvousSpec spec;
  std::string backend_name = "gloo";
  std::int64_t elements = 1 << 20;
  int timeout_s = 60;
  bool stall = false;
  int interrupt_after_ms = -1;
  app.add_option("--backend", backend_name)->check(CLI::IsMember({"gloo", "nccl"}));
  app.add_option("--rank", spec.rank)->required();
  app.add_option("--world-size", spec.world_size)->required();
  app.add_option("--host", spec.host);
  app.add_option("--port", spec.port)->required();
  app.add_option("--prefix", spec.prefix);
  app.add_option("--elements", elements)->check(CLI::Range(std::int64_t{1}, std::int64_t{1} << 31));
  app.add_option("--timeout", timeout_s)->check(CLI::PositiveNumber);
  app.add_flag("--stall", stall, "join, then take no part in any collective");
  app.add_option("--interrupt-after-ms", interrupt_after_ms, "interrupt every wait this long after the start")
      ->check(CLI::NonNegativeNumber);
  CLI11_PARSE(app, argc, argv);
  spec.timeout = std::chrono::seconds(timeout_s);
  const auto start = std::chrono::steady_clock::now();
  const auto since_start_s = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  if (interrupt_after_ms >= 0) {
    const auto at = start + std::chrono::milliseconds(interrupt_after_ms);
    spec.interrupt = [at] { return std::chrono::steady_clock::now() >= at; };
  }

  try {
    const auto backend = toda::worker::parse_collective_backend(backend_name);
    const int device = backend == toda::worker::CollectiveBackend::kNccl ? spec.rank : -1;
    auto group = toda::worker::ProcessGroup::join(spec, backend, device);
    if (stall) {
      spdlog::info("collective-check rank {}: joined, stalling", spec.rank);
      std::this_thread::sleep_for(std::chrono::seconds(timeout_s + 5));
      return 0;
    }
    const auto options = at::TensorOptions()
                             .dtype(at::kFloat)
                             .device(device >= 0 ? at::Device(at::kCUDA, static_cast<c10::DeviceIndex>(device))
                                                 : at::Device(at::kCPU));
    const int w = group->world_size();
    const at::Tensor ramp = at::arange(elements, options);
    at::Tensor a = ramp * float(spec.rank + 1);
    at::Tensor b = at::full({7}, float(spec.rank), options);
    group->all_reduce_sum({a, b});
    const bool sum_ok = at::equal(a, ramp * float(w * (w + 1) / 2)) &&
                        at::equal(b, at::full({7}, float(w * (w - 1) / 2), options));

    at::Tensor c = at::full({3}, float(spec.rank == 0 ? 42 : -1), options);
    group->broadcast({c}, 0);
    const bool broadcast_ok = at::equal(c, at::full({3}, 42.f, options));

    // Timed plain all-reduce, for orientation (bench/ holds the real measurements).
    group->barrier();
    const auto t0 = std::chrono::steady_clock::now();
    group->all_reduce_sum({a});
    if (device >= 0) a.cpu();
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    group->barrier();
    spdlog::info("collective-check rank {}/{} {}: sum {}, broadcast {}, {} floats all-reduced in {:.2f} ms",
                 spec.rank, w, backend_name, sum_ok ? "ok" : "WRONG", broadcast_ok ? "ok" : "WRONG",
                 elements, ms);
    return sum_ok && broadcast_ok ? 0 : 1;
  } catch (const toda::worker::CollectiveInterrupted& e) {
    spdlog::warn("collective-check rank {}: {} after {:.2f} s", spec.rank, e.what(), since_start_s());
    spdlog::default_logger()->flush();
    std::_Exit(3);
  } catch (const std::exception& e) {
    spdlog::error("collective-check rank {}: {} after {:.2f} s", spec.rank, e.what(), since_start_s());
    return 2;
  }
}
