// toda.v1.Experiments over gRPC: each method names its caller
// (access_control.h), checks what that caller may do, and forwards to the
// Coordinator (which validates the request) through handle_rpc, so status
// codes and metrics are uniform (see experiments.proto for what each call
// guarantees). Submissions, cancellations, resumptions, retries,
// resubmissions, deletions and downloads leave an audit line in the log.
#pragma once

#include <functional>
#include <string>

#include "proto/open_stream_limit.h"
#include "server/access_control.h"
#include "server/coordinator.h"
#include "toda/v1/experiments.grpc.pb.h"

namespace toda::server {

class ExperimentsService final : public v1::Experiments::Service {
 public:
  // `coordinator` and `access` must outlive the service; `metrics` may be
  // null. One caller holds at most `max_watches_per_caller` watch streams
  // (<= 0: no cap).
  ExperimentsService(Coordinator& coordinator, CoordinatorMetrics* metrics, const AccessPolicy& access,
                     int max_watches_per_caller)
      : coordinator_(coordinator), metrics_(metrics), access_(access), watches_(max_watches_per_caller) {}

  grpc::Status SubmitExperiment(grpc::ServerContext* context, const v1::SubmitExperimentRequest* request,
                                v1::SubmitExperimentResponse* response) override;
  grpc::Status GetExperiment(grpc::ServerContext* context, const v1::GetExperimentRequest* request,
                             v1::Experiment* response) override;
  grpc::Status ListExperiments(grpc::ServerContext* context, const v1::ListExperimentsRequest* request,
                               v1::ListExperimentsResponse* response) override;
  grpc::Status CancelExperiment(grpc::ServerContext* context, const v1::CancelExperimentRequest* request,
                                v1::Experiment* response) override;
  grpc::Status WatchExperiment(grpc::ServerContext* context, const v1::WatchExperimentRequest* request,
                               grpc::ServerWriter<v1::ExperimentEvent>* writer) override;
  grpc::Status GetResults(grpc::ServerContext* context, const v1::GetResultsRequest* request,
                          v1::GetResultsResponse* response) override;
  grpc::Status ResumeExperiment(grpc::ServerContext* context, const v1::ResumeExperimentRequest* request,
                                v1::Experiment* response) override;
  grpc::Status RetryExperiment(grpc::ServerContext* context, const v1::RetryExperimentRequest* request,
                               v1::Experiment* response) override;
  grpc::Status ResubmitExperiment(grpc::ServerContext* context, const v1::ResubmitExperimentRequest* request,
                                  v1::SubmitExperimentResponse* response) override;
  grpc::Status DeleteExperiment(grpc::ServerContext* context, const v1::DeleteExperimentRequest* request,
                                v1::DeleteExperimentResponse* response) override;
  grpc::Status ListArtifacts(grpc::ServerContext* context, const v1::ListArtifactsRequest* request,
                             v1::ListArtifactsResponse* response) override;
  grpc::Status DownloadArtifact(grpc::ServerContext* context, const v1::DownloadArtifactRequest* request,
                                grpc::ServerWriter<v1::ArtifactChunk>* writer) override;
  grpc::Status StreamLogs(grpc::ServerContext* context, const v1::StreamLogsRequest* request,
                          grpc::ServerWriter<v1::LogBatch>* writer) override;

 private:
  // The caller, who must be a user or an admin.
  Principal experiment_caller(const grpc::ServerContext& context, const std::string& action) const;
  // One of the caller's open watch streams (watches and followed logs);
  // RESOURCE_EXHAUSTED when it holds its limit already.
  rpc::OpenStreamLimit::Slot watch_slot(const Principal& caller);
  // A caller's call that changes an experiment: the caller must own it (or
  // be an admin); `call` runs, and an audit line records the outcome, a
  // refusal too.
  void audited(const grpc::ServerContext& context, const std::string& verb, const std::string& id,
               const std::string& reason, const std::function<void(const Principal&)>& call);

  Coordinator& coordinator_;
  CoordinatorMetrics* metrics_;
  const AccessPolicy& access_;
  rpc::OpenStreamLimit watches_;
};

}  // namespace toda::server
