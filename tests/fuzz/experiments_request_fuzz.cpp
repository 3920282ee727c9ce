// Fuzzes toda.v1.Experiments' requests (Submit, Get, List, Cancel, Watch,
// GetResults, Resume, Retry, Resubmit, Delete, ListArtifacts,
// DownloadArtifact, StreamLogs) as the coordinator receives them: arbitrary bytes parsed as the
// request, then the checks the service runs (the Coordinator's validation,
// config parsing and path confinement, and the user's ownership rules of
// access_control.h). rpc_fuzz_support.h has the input layout and the state.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "server/access_control.h"
#include "tests/fuzz/rpc_fuzz_support.h"
#include "toda/v1/experiments.pb.h"

namespace {

using namespace toda;
using toda::fuzz::expect_clean_outcome;

const server::Principal& alice() {
  static const server::Principal p{"alice", {server::Role::kUser}};
  return p;
}

template <typename Request>
bool parse(Request& request, const std::uint8_t* data, std::size_t size) {
  return request.ParseFromArray(data, static_cast<int>(size));
}

void write_seeds(const std::string& dir) {
  const toda::fuzz::FuzzCluster c;
  v1::SubmitExperimentRequest submit;
  submit.set_config_yaml(toda::fuzz::kFuzzConfig);
  toda::fuzz::write_seed(dir, "submit", 0, submit);
  submit.set_name("named run");
  submit.set_idempotency_key("fuzz-3");
  submit.add_overrides("seed=4");
  submit.add_overrides("service.trainers=2");
  toda::fuzz::write_seed(dir, "submit-overrides", 0, submit);
  submit.set_idempotency_key("fuzz-1");  // alice's experiment, another config: ALREADY_EXISTS
  toda::fuzz::write_seed(dir, "submit-key-reused", 0, submit);
  v1::SubmitExperimentRequest paths;
  paths.set_config_yaml(
      "name: paths\nmodel: ../models/tiny.yaml\noutput_dir: /etc/x\n"
      "data: {source: {format: waymo, root: /srv/datasets/waymo, split: train}}\n"
      "stages: [targetmix, {stage: evaluate, trainers: 1, augmenters: 0, steps: 0}]\n");
  toda::fuzz::write_seed(dir, "submit-paths", 0, paths);
  v1::GetExperimentRequest get;
  get.set_id(c.experiment);
  toda::fuzz::write_seed(dir, "get", 1, get);
  get.set_id(c.queued);
  toda::fuzz::write_seed(dir, "get-other-owner", 1, get);
  v1::ListExperimentsRequest list;
  list.set_page_size(1);
  list.add_states(v1::EXPERIMENT_STATE_QUEUED);
  toda::fuzz::write_seed(dir, "list", 2, list);
  list.Clear();
  list.set_page_token("1");
  toda::fuzz::write_seed(dir, "list-page", 2, list);
  v1::CancelExperimentRequest cancel;
  cancel.set_id(c.experiment);
  cancel.set_reason("fuzz");
  toda::fuzz::write_seed(dir, "cancel", 3, cancel);
  v1::WatchExperimentRequest watch;
  watch.set_id(c.experiment);
  toda::fuzz::write_seed(dir, "watch", 4, watch);
  v1::GetResultsRequest results;
  results.set_id(c.experiment);
  toda::fuzz::write_seed(dir, "results", 5, results);
  v1::ResumeExperimentRequest resume;
  resume.set_id(c.experiment);
  toda::fuzz::write_seed(dir, "resume", 6, resume);
  v1::RetryExperimentRequest retry;
  retry.set_id(c.experiment);
  retry.set_reason("fuzz");
  toda::fuzz::write_seed(dir, "retry", 7, retry);
  v1::ResubmitExperimentRequest resubmit;
  resubmit.set_id(c.experiment);
  resubmit.add_overrides("seed=8");
  resubmit.set_idempotency_key("fuzz-resubmit");
  toda::fuzz::write_seed(dir, "resubmit", 8, resubmit);
  v1::DeleteExperimentRequest remove;
  remove.set_id(c.experiment);
  toda::fuzz::write_seed(dir, "delete", 9, remove);
  v1::ListArtifactsRequest artifacts;
  artifacts.set_id(c.experiment);
  toda::fuzz::write_seed(dir, "artifacts", 10, artifacts);
  v1::DownloadArtifactRequest download;
  download.set_id(c.experiment);
  download.set_path("targetmix/g0/../../../coordinator.db");
  toda::fuzz::write_seed(dir, "download-escape", 11, download);
  v1::StreamLogsRequest logs;
  logs.set_id(c.experiment);
  logs.set_stage(v1::STAGE_TARGETMIX);
  logs.set_rank(0);
  logs.set_tail(5);
  toda::fuzz::write_seed(dir, "logs", 12, logs);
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
  const int method = data[0] % 13;
  ++data;
  --size;
  auto& c = toda::fuzz::cluster_for_input();
  auto& core = *c.coordinator;
  switch (method) {
    case 0: {
      v1::SubmitExperimentRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("SubmitExperiment", [&] {
        const auto response = core.submit(r, alice().name);
        if (response.experiment().owner() != alice().name) std::abort();
        server::require_access(alice(), response.experiment(), "read");
      });
      break;
    }
    case 1: {
      v1::GetExperimentRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("GetExperiment", [&] { server::require_access(alice(), core.get(r.id()), "read"); });
      break;
    }
    case 2: {
      v1::ListExperimentsRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("ListExperiments", [&] {
        const auto response = core.list(r);
        for (const auto& e : response.experiments()) (void)server::may_access(alice(), e);
      });
      break;
    }
    case 3: {
      v1::CancelExperimentRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("CancelExperiment", [&] {
        server::require_access(alice(), core.get(r.id()), "cancel");
        core.cancel(r);
      });
      break;
    }
    case 4: {
      v1::WatchExperimentRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("WatchExperiment", [&] {
        server::require_access(alice(), core.get(r.id()), "watch");
        core.watch(
            r.id(),
            [&](const v1::ExperimentEvent& event) {
              if (event.experiment_id() != r.id()) std::abort();
              return false;
            },
            [] { return true; });
      });
      break;
    }
    case 5: {
      v1::GetResultsRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("GetResults", [&] {
        server::require_access(alice(), core.get(r.id()), "read the results of");
        core.results(r.id());
      });
      break;
    }
    case 6: {
      v1::ResumeExperimentRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("ResumeExperiment", [&] {
        server::require_access(alice(), core.get(r.id()), "resume");
        core.resume(r, alice().name);
      });
      break;
    }
    case 7: {
      v1::RetryExperimentRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("RetryExperiment", [&] {
        server::require_access(alice(), core.get(r.id()), "retry");
        core.retry(r, alice().name);
      });
      break;
    }
    case 8: {
      v1::ResubmitExperimentRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("ResubmitExperiment", [&] {
        server::require_access(alice(), core.get(r.id()), "resubmit");
        const auto response = core.resubmit(r, alice().name);
        if (response.experiment().owner() != alice().name) std::abort();
      });
      break;
    }
    case 9: {
      v1::DeleteExperimentRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("DeleteExperiment", [&] {
        server::require_access(alice(), core.get(r.id()), "delete");
        core.remove(r);
      });
      break;
    }
    case 10: {
      v1::ListArtifactsRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("ListArtifacts", [&] {
        server::require_access(alice(), core.get(r.id()), "list the artifacts of");
        core.list_artifacts(r.id());
      });
      break;
    }
    case 11: {
      v1::DownloadArtifactRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("DownloadArtifact", [&] {
        server::require_access(alice(), core.get(r.id()), "download");
        core.download_artifact(r, [](const v1::ArtifactChunk&) { return false; });
      });
      break;
    }
    case 12: {
      v1::StreamLogsRequest r;
      if (!parse(r, data, size)) return 0;
      expect_clean_outcome("StreamLogs", [&] {
        server::require_access(alice(), core.get(r.id()), "read the logs of");
        core.stream_logs(r, [](const v1::LogBatch&) { return false; }, [] { return true; });
      });
      break;
    }
  }
  return 0;
}
