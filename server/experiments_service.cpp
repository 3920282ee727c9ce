#include "server/experiments_service.h"

#include "server/rpc_handler.h"

namespace toda::server {

grpc::Status ExperimentsService::SubmitExperiment(grpc::ServerContext*, const v1::SubmitExperimentRequest* request,
                                                  v1::SubmitExperimentResponse* response) {
  return handle_rpc(metrics_, "SubmitExperiment", [&] { *response = coordinator_.submit(*request); });
}

grpc::Status ExperimentsService::GetExperiment(grpc::ServerContext*, const v1::GetExperimentRequest* request,
                                               v1::Experiment* response) {
  return handle_rpc(metrics_, "GetExperiment", [&] { *response = coordinator_.get(request->id()); });
}

grpc::Status ExperimentsService::ListExperiments(grpc::ServerContext*, const v1::ListExperimentsRequest* request,
                                                 v1::ListExperimentsResponse* response) {
  return handle_rpc(metrics_, "ListExperiments", [&] { *response = coordinator_.list(*request); });
}

grpc::Status ExperimentsService::CancelExperiment(grpc::ServerContext*, const v1::CancelExperimentRequest* request,
                                                  v1::Experiment* response) {
  return handle_rpc(metrics_, "CancelExperiment", [&] { *response = coordinator_.cancel(*request); });
}

grpc::Status ExperimentsService::WatchExperiment(grpc::ServerContext* context,
                                                 const v1::WatchExperimentRequest* request,
                                                 grpc::ServerWriter<v1::ExperimentEvent>* writer) {
  return handle_rpc(metrics_, "WatchExperiment", [&] {
    coordinator_.watch(
        request->id(), [&](const v1::ExperimentEvent& event) { return writer->Write(event); },
        [&] { return context->IsCancelled(); });
  });
}

grpc::Status ExperimentsService::GetResults(grpc::ServerContext*, const v1::GetResultsRequest* request,
                                            v1::GetResultsResponse* response) {
  return handle_rpc(metrics_, "GetResults", [&] { *response = coordinator_.results(request->id()); });
}

}  // namespace toda::server
