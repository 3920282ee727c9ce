// Fuzzes toda.v1.Workers' requests (RegisterWorker, Heartbeat, GetAssignment,
// ReportProgress, CompleteAssignment, DeregisterWorker, ListWorkers, SendLogs) as the
// coordinator receives them: arbitrary bytes parsed as the request, then the
// Coordinator's checks and state changes. rpc_fuzz_support.h has the input
// layout and the state the requests meet.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "tests/fuzz/rpc_fuzz_support.h"
#include "toda/v1/workers.pb.h"

namespace {

using namespace toda;
using toda::fuzz::expect_clean_outcome;

template <typename Request>
bool parse(Request& request, const std::uint8_t* data, std::size_t size) {
  return request.ParseFromArray(data, static_cast<int>(size));
}

void write_seeds(const std::string& dir) {
  const toda::fuzz::FuzzCluster c;
  v1::RegisterWorkerRequest reg;
  reg.set_role(v1::WORKER_ROLE_TRAINER);
  reg.set_host("gpu1");
  reg.mutable_resources()->set_gpus(8);
  reg.set_store_port(29500);
  reg.set_metrics_address("gpu1:9465");
  toda::fuzz::write_seed(dir, "register-trainer", 0, reg);
  reg.Clear();
  reg.set_role(v1::WORKER_ROLE_AUGMENTER);
  reg.set_host("cpu1");
  reg.set_data_address("cpu1:7001");
  reg.set_worker_id(c.augmenter);
  toda::fuzz::write_seed(dir, "register-again", 0, reg);
  v1::HeartbeatRequest beat;
  beat.set_worker_id(c.trainer);
  beat.set_generation(c.trainer_generation);
  toda::fuzz::write_seed(dir, "heartbeat", 1, beat);
  v1::GetAssignmentRequest get;
  get.set_worker_id(c.trainer);
  get.set_generation(c.trainer_generation);
  get.set_wait_ms(10);
  toda::fuzz::write_seed(dir, "get-assignment", 2, get);
  v1::ReportProgressRequest progress;
  progress.set_worker_id(c.trainer);
  progress.set_generation(c.trainer_generation);
  progress.set_assignment_id(c.assignment);
  auto* p = progress.mutable_progress();
  p->set_step(10);
  p->set_total_steps(100);
  p->set_loss(1.5);
  p->set_samples_per_second(30);
  (*progress.mutable_metrics())["loss/hm"] = 0.5;
  auto* ckpt = progress.add_artifacts();
  ckpt->set_kind(v1::ARTIFACT_KIND_CHECKPOINT);
  ckpt->set_uri(c.experiment + "/targetmix/g0/step_00000010.pt");
  ckpt->set_step(10);
  toda::fuzz::write_seed(dir, "progress", 3, progress);
  v1::CompleteAssignmentRequest done;
  done.set_worker_id(c.trainer);
  done.set_generation(c.trainer_generation);
  done.set_assignment_id(c.assignment);
  done.set_success(true);
  auto* row = done.add_results();
  row->set_run("toda");
  row->set_ap(0.5);
  (*row->mutable_metrics())["nds"] = 0.4;
  auto* profile = done.mutable_profile();
  profile->set_wall_seconds(12);
  (*profile->mutable_phase_seconds())["forward"] = 3;
  toda::fuzz::write_seed(dir, "complete", 4, done);
  done.Clear();
  done.set_worker_id(c.trainer);
  done.set_generation(c.trainer_generation);
  done.set_assignment_id(c.assignment);
  done.set_error("out of memory");
  done.set_retryable(true);
  toda::fuzz::write_seed(dir, "complete-failed", 4, done);
  v1::DeregisterWorkerRequest bye;
  bye.set_worker_id(c.augmenter);
  bye.set_generation(c.augmenter_generation);
  toda::fuzz::write_seed(dir, "deregister", 5, bye);
  v1::ListWorkersRequest list;
  list.set_include_lost(true);
  toda::fuzz::write_seed(dir, "list", 6, list);
  v1::SendLogsRequest logs;
  logs.set_worker_id(c.trainer);
  logs.set_generation(c.trainer_generation);
  logs.set_assignment_id(c.assignment);
  logs.set_dropped_lines(2);
  auto* line = logs.add_lines();
  line->set_time_unix_ms(1);
  line->set_level("warning");
  line->set_text("a log line");
  toda::fuzz::write_seed(dir, "send-logs", 7, logs);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  toda::fuzz::quiet_logs();
  if (const char* dir = toda::fuzz::seeds_dir()) {
    write_seeds(dir);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const int method = data[0] % 8;
  ++data;
  --size;
  auto& core = *toda::fuzz::cluster_for_input().coordinator;
  switch (method) {
    case 0: {
      v1::RegisterWorkerRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("RegisterWorker", [&] {
        const auto response = core.register_worker(r);
        if (response.worker_id().empty() || response.generation() < 0) std::abort();
      });
      break;
    }
    case 1: {
      v1::HeartbeatRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("Heartbeat", [&] { core.heartbeat(r); });
      break;
    }
    case 2: {
      v1::GetAssignmentRequest r;
      if (!parse(r, data, size)) return 0;
      // The long poll ends at once: `stop` is the call's cancellation.
      expect_clean_outcome("GetAssignment", [&] { core.get_assignment(r, [] { return true; }); });
      break;
    }
    case 3: {
      v1::ReportProgressRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("ReportProgress", [&] { core.report_progress(r); });
      break;
    }
    case 4: {
      v1::CompleteAssignmentRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("CompleteAssignment", [&] { core.complete(r); });
      break;
    }
    case 5: {
      v1::DeregisterWorkerRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("DeregisterWorker", [&] { core.deregister(r); });
      break;
    }
    case 6: {
      v1::ListWorkersRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("ListWorkers", [&] { core.list_workers(r); });
      break;
    }
    case 7: {
      v1::SendLogsRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("SendLogs", [&] { core.send_logs(r); });
      break;
    }
  }
  return 0;
}
