#include "server/experiments_service.h"

#include <spdlog/spdlog.h>

#include <functional>
#include <optional>

#include "server/rpc_handler.h"

namespace toda::server {

Principal ExperimentsService::experiment_caller(const grpc::ServerContext& context, const std::string& action) const {
  Principal caller = authenticate(context, access_);
  require_role(caller, {Role::kUser}, action);
  return caller;
}

grpc::Status ExperimentsService::SubmitExperiment(grpc::ServerContext* context,
                                                  const v1::SubmitExperimentRequest* request,
                                                  v1::SubmitExperimentResponse* response) {
  return handle_rpc(metrics_, "SubmitExperiment", [&] {
    const Principal caller = experiment_caller(*context, "submit experiments");
    try {
      *response = coordinator_.submit(*request, caller.name);
    } catch (const std::exception& e) {
      spdlog::info("audit: submit by {} from {} refused: {}", describe(caller), context->peer(), e.what());
      throw;
    }
    spdlog::info("audit: submit by {} from {}: {} '{}'{}", describe(caller), context->peer(),
                 response->experiment().id(), response->experiment().name(),
                 response->created() ? "" : " (idempotent repeat)");
  });
}

grpc::Status ExperimentsService::GetExperiment(grpc::ServerContext* context, const v1::GetExperimentRequest* request,
                                               v1::Experiment* response) {
  return handle_rpc(metrics_, "GetExperiment", [&] {
    const Principal caller = experiment_caller(*context, "read experiments");
    auto experiment = coordinator_.get(request->id());
    require_access(caller, experiment, "read");
    *response = std::move(experiment);
  });
}

grpc::Status ExperimentsService::ListExperiments(grpc::ServerContext* context,
                                                 const v1::ListExperimentsRequest* request,
                                                 v1::ListExperimentsResponse* response) {
  return handle_rpc(metrics_, "ListExperiments", [&] {
    const Principal caller = experiment_caller(*context, "list experiments");
    *response = coordinator_.list(*request);
    if (caller.has(Role::kAdmin)) return;
    // A user's pages hold only its own experiments; the page token still
    // walks every experiment, so paging stays correct.
    auto* experiments = response->mutable_experiments();
    for (int i = experiments->size() - 1; i >= 0; --i) {
      if (!may_access(caller, experiments->Get(i))) experiments->DeleteSubrange(i, 1);
    }
  });
}

grpc::Status ExperimentsService::CancelExperiment(grpc::ServerContext* context,
                                                  const v1::CancelExperimentRequest* request,
                                                  v1::Experiment* response) {
  return handle_rpc(metrics_, "CancelExperiment", [&] {
    const Principal caller = experiment_caller(*context, "cancel experiments");
    try {
      require_access(caller, coordinator_.get(request->id()), "cancel");
      *response = coordinator_.cancel(*request);
    } catch (const std::exception& e) {
      spdlog::info("audit: cancel of {} by {} from {} refused: {}", request->id(), describe(caller), context->peer(),
                   e.what());
      throw;
    }
    spdlog::info("audit: cancel of {} by {} from {}{}", request->id(), describe(caller), context->peer(),
                 request->reason().empty() ? "" : ": " + request->reason());
  });
}

grpc::Status ExperimentsService::ResumeExperiment(grpc::ServerContext* context,
                                                  const v1::ResumeExperimentRequest* request,
                                                  v1::Experiment* response) {
  return handle_rpc(metrics_, "ResumeExperiment", [&] {
    const Principal caller = experiment_caller(*context, "resume experiments");
    try {
      require_access(caller, coordinator_.get(request->id()), "resume");
      *response = coordinator_.resume(*request, caller.name);
    } catch (const std::exception& e) {
      spdlog::info("audit: resume of {} by {} from {} refused: {}", request->id(), describe(caller), context->peer(),
                   e.what());
      throw;
    }
    spdlog::info("audit: resume of {} by {} from {}{}", request->id(), describe(caller), context->peer(),
                 request->reason().empty() ? "" : ": " + request->reason());
  });
}

rpc::OpenStreamLimit::Slot ExperimentsService::watch_slot(const Principal& caller) {
  auto slot = watches_.try_open(caller.name);
  if (!slot) {
    throw CoordinatorError(grpc::StatusCode::RESOURCE_EXHAUSTED,
                           caller.name + " already holds " + std::to_string(watches_.per_caller()) +
                               " open watch streams, the most one caller may; close one first");
  }
  return std::move(*slot);
}

void ExperimentsService::audited(const grpc::ServerContext& context, const std::string& verb, const std::string& id,
                                 const std::string& reason, const std::function<void(const Principal&)>& call) {
  const Principal caller = experiment_caller(context, verb + " experiments");
  try {
    require_access(caller, coordinator_.get(id), verb);
    call(caller);
  } catch (const std::exception& e) {
    spdlog::info("audit: {} of {} by {} from {} refused: {}", verb, id, describe(caller), context.peer(), e.what());
    throw;
  }
  spdlog::info("audit: {} of {} by {} from {}{}", verb, id, describe(caller), context.peer(),
               reason.empty() ? "" : ": " + reason);
}

grpc::Status ExperimentsService::RetryExperiment(grpc::ServerContext* context,
                                                 const v1::RetryExperimentRequest* request,
                                                 v1::Experiment* response) {
  return handle_rpc(metrics_, "RetryExperiment", [&] {
    audited(*context, "retry", request->id(), request->reason(),
            [&](const Principal& caller) { *response = coordinator_.retry(*request, caller.name); });
  });
}

grpc::Status ExperimentsService::ResubmitExperiment(grpc::ServerContext* context,
                                                    const v1::ResubmitExperimentRequest* request,
                                                    v1::SubmitExperimentResponse* response) {
  return handle_rpc(metrics_, "ResubmitExperiment", [&] {
    std::string overrides;
    for (const auto& o : request->overrides()) overrides += (overrides.empty() ? "" : " ") + o;
    audited(*context, "resubmit", request->id(), overrides, [&](const Principal& caller) {
      *response = coordinator_.resubmit(*request, caller.name);
    });
    spdlog::info("audit: resubmission of {} is {}{}", request->id(), response->experiment().id(),
                 response->created() ? "" : " (idempotent repeat)");
  });
}

grpc::Status ExperimentsService::DeleteExperiment(grpc::ServerContext* context,
                                                  const v1::DeleteExperimentRequest* request,
                                                  v1::DeleteExperimentResponse* response) {
  return handle_rpc(metrics_, "DeleteExperiment", [&] {
    audited(*context, "delete", request->id(), "",
            [&](const Principal&) { *response = coordinator_.remove(*request); });
  });
}

grpc::Status ExperimentsService::ListArtifacts(grpc::ServerContext* context, const v1::ListArtifactsRequest* request,
                                               v1::ListArtifactsResponse* response) {
  return handle_rpc(metrics_, "ListArtifacts", [&] {
    const Principal caller = experiment_caller(*context, "list artifacts");
    require_access(caller, coordinator_.get(request->id()), "list the artifacts of");
    *response = coordinator_.list_artifacts(request->id());
  });
}

grpc::Status ExperimentsService::DownloadArtifact(grpc::ServerContext* context,
                                                  const v1::DownloadArtifactRequest* request,
                                                  grpc::ServerWriter<v1::ArtifactChunk>* writer) {
  return handle_rpc(metrics_, "DownloadArtifact", [&] {
    audited(*context, "download", request->id(), request->path(), [&](const Principal&) {
      coordinator_.download_artifact(*request, [&](const v1::ArtifactChunk& chunk) {
        return !context->IsCancelled() && writer->Write(chunk);
      });
    });
  });
}

grpc::Status ExperimentsService::StreamLogs(grpc::ServerContext* context, const v1::StreamLogsRequest* request,
                                            grpc::ServerWriter<v1::LogBatch>* writer) {
  return handle_rpc(metrics_, "StreamLogs", [&] {
    const Principal caller = experiment_caller(*context, "read logs");
    require_access(caller, coordinator_.get(request->id()), "read the logs of");
    // A followed stream counts against the caller's open watch streams.
    std::optional<rpc::OpenStreamLimit::Slot> slot;
    if (request->follow()) slot.emplace(watch_slot(caller));
    coordinator_.stream_logs(
        *request, [&](const v1::LogBatch& batch) { return writer->Write(batch); },
        [&] { return context->IsCancelled(); });
  });
}

grpc::Status ExperimentsService::WatchExperiment(grpc::ServerContext* context,
                                                 const v1::WatchExperimentRequest* request,
                                                 grpc::ServerWriter<v1::ExperimentEvent>* writer) {
  return handle_rpc(metrics_, "WatchExperiment", [&] {
    const Principal caller = experiment_caller(*context, "watch experiments");
    require_access(caller, coordinator_.get(request->id()), "watch");
    const auto slot = watch_slot(caller);
    coordinator_.watch(
        request->id(), [&](const v1::ExperimentEvent& event) { return writer->Write(event); },
        [&] { return context->IsCancelled(); });
  });
}

grpc::Status ExperimentsService::GetResults(grpc::ServerContext* context, const v1::GetResultsRequest* request,
                                            v1::GetResultsResponse* response) {
  return handle_rpc(metrics_, "GetResults", [&] {
    const Principal caller = experiment_caller(*context, "read results");
    require_access(caller, coordinator_.get(request->id()), "read the results of");
    *response = coordinator_.results(request->id());
  });
}

}  // namespace toda::server
