// toda.v1.Experiments over gRPC: each method forwards to the Coordinator
// (which validates the request) through handle_rpc, so status codes and
// metrics are uniform (see experiments.proto for what each call guarantees).
#pragma once

#include "server/coordinator.h"
#include "toda/v1/experiments.grpc.pb.h"

namespace toda::server {

class ExperimentsService final : public v1::Experiments::Service {
 public:
  // `coordinator` must outlive the service; `metrics` may be null.
  ExperimentsService(Coordinator& coordinator, CoordinatorMetrics* metrics)
      : coordinator_(coordinator), metrics_(metrics) {}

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

 private:
  Coordinator& coordinator_;
  CoordinatorMetrics* metrics_;
};

}  // namespace toda::server
