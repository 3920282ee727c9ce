#include "client/coordinator_client.h"

#include <cstdlib>

#include "proto/rpc_host.h"

namespace toda::client {

namespace {

// Reads a server stream to its end, handing each message to `on_message`;
// an exception from it cancels the call first. The final status.
template <typename Message, typename Open>
grpc::Status read_stream(Open open, const std::function<void(const Message&)>& on_message) {
  grpc::ClientContext context;
  auto reader = open(&context);
  Message message;
  try {
    while (reader->Read(&message)) on_message(message);
  } catch (...) {
    context.TryCancel();
    (void)reader->Finish();
    throw;
  }
  return reader->Finish();
}

}  // namespace

CoordinatorCallError::CoordinatorCallError(grpc::StatusCode code, const std::string& message)
    : std::runtime_error(std::string(rpc::status_code_name(code)) + ": " + message), code_(code) {}

std::string default_coordinator_address() {
  const char* env = std::getenv("TODA_COORDINATOR");
  return env && *env ? std::string(env) : std::string("127.0.0.1:50051");
}

CoordinatorClient::CoordinatorClient(const CoordinatorClientOptions& options) : options_(options) {
  if (options_.target.empty()) throw std::invalid_argument("the coordinator address is empty");
  channel_ = rpc::make_channel(options_.target);
  // Fail fast on a refused connection, and after the timeout on silence.
  const auto deadline = std::chrono::system_clock::now() + options_.connect_timeout;
  auto state = channel_->GetState(true);
  while (state != GRPC_CHANNEL_READY) {
    if (state == GRPC_CHANNEL_TRANSIENT_FAILURE || state == GRPC_CHANNEL_SHUTDOWN) {
      throw CoordinatorUnreachable("cannot reach the coordinator at " + options_.target + " (connection failed)");
    }
    if (!channel_->WaitForStateChange(state, deadline)) {
      throw CoordinatorUnreachable("cannot reach the coordinator at " + options_.target + " (no answer within " +
                                   std::to_string(options_.connect_timeout.count()) + " ms)");
    }
    state = channel_->GetState(true);
  }
  experiments_ = v1::Experiments::NewStub(channel_);
  workers_ = v1::Workers::NewStub(channel_);
}

void CoordinatorClient::check(const grpc::Status& status) const {
  if (status.ok()) return;
  if (status.error_code() == grpc::StatusCode::UNAVAILABLE) {
    throw CoordinatorUnreachable("lost the coordinator at " + options_.target + ": " + status.error_message());
  }
  throw CoordinatorCallError(status.error_code(), status.error_message());
}

std::unique_ptr<grpc::ClientContext> CoordinatorClient::context() const {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() + options_.call_timeout);
  return context;
}

v1::SubmitExperimentResponse CoordinatorClient::submit(const v1::SubmitExperimentRequest& request) {
  v1::SubmitExperimentResponse response;
  check(experiments_->SubmitExperiment(context().get(), request, &response));
  return response;
}

v1::Experiment CoordinatorClient::get(const std::string& id) {
  v1::GetExperimentRequest request;
  request.set_id(id);
  v1::Experiment response;
  check(experiments_->GetExperiment(context().get(), request, &response));
  return response;
}

v1::ListExperimentsResponse CoordinatorClient::list(const v1::ListExperimentsRequest& request) {
  v1::ListExperimentsResponse response;
  check(experiments_->ListExperiments(context().get(), request, &response));
  return response;
}

v1::Experiment CoordinatorClient::cancel(const std::string& id, const std::string& reason) {
  v1::CancelExperimentRequest request;
  request.set_id(id);
  request.set_reason(reason);
  v1::Experiment response;
  check(experiments_->CancelExperiment(context().get(), request, &response));
  return response;
}

v1::Experiment CoordinatorClient::resume(const std::string& id, const std::string& reason) {
  v1::ResumeExperimentRequest request;
  request.set_id(id);
  request.set_reason(reason);
  v1::Experiment response;
  check(experiments_->ResumeExperiment(context().get(), request, &response));
  return response;
}

v1::GetResultsResponse CoordinatorClient::results(const std::string& id) {
  v1::GetResultsRequest request;
  request.set_id(id);
  v1::GetResultsResponse response;
  check(experiments_->GetResults(context().get(), request, &response));
  return response;
}

v1::ListWorkersResponse CoordinatorClient::workers(bool include_lost) {
  v1::ListWorkersRequest request;
  request.set_include_lost(include_lost);
  v1::ListWorkersResponse response;
  check(workers_->ListWorkers(context().get(), request, &response));
  return response;
}

void CoordinatorClient::watch(const std::string& id,
                              const std::function<void(const v1::ExperimentEvent&)>& on_event) {
  v1::WatchExperimentRequest request;
  request.set_id(id);
  check(read_stream<v1::ExperimentEvent>(
      [&](grpc::ClientContext* c) { return experiments_->WatchExperiment(c, request); }, on_event));
}

v1::Experiment CoordinatorClient::retry(const std::string& id, const std::string& reason) {
  v1::RetryExperimentRequest request;
  request.set_id(id);
  request.set_reason(reason);
  v1::Experiment response;
  check(experiments_->RetryExperiment(context().get(), request, &response));
  return response;
}

v1::SubmitExperimentResponse CoordinatorClient::resubmit(const v1::ResubmitExperimentRequest& request) {
  v1::SubmitExperimentResponse response;
  check(experiments_->ResubmitExperiment(context().get(), request, &response));
  return response;
}

v1::DeleteExperimentResponse CoordinatorClient::remove(const std::string& id) {
  v1::DeleteExperimentRequest request;
  request.set_id(id);
  v1::DeleteExperimentResponse response;
  check(experiments_->DeleteExperiment(context().get(), request, &response));
  return response;
}

v1::ListArtifactsResponse CoordinatorClient::artifacts(const std::string& id) {
  v1::ListArtifactsRequest request;
  request.set_id(id);
  v1::ListArtifactsResponse response;
  check(experiments_->ListArtifacts(context().get(), request, &response));
  return response;
}

void CoordinatorClient::download(const std::string& id, const std::string& path,
                                 const std::function<void(const v1::ArtifactChunk&)>& on_chunk) {
  v1::DownloadArtifactRequest request;
  request.set_id(id);
  request.set_path(path);
  check(read_stream<v1::ArtifactChunk>(
      [&](grpc::ClientContext* c) { return experiments_->DownloadArtifact(c, request); }, on_chunk));
}

void CoordinatorClient::logs(const v1::StreamLogsRequest& request,
                             const std::function<void(const v1::LogBatch&)>& on_batch) {
  check(read_stream<v1::LogBatch>([&](grpc::ClientContext* c) { return experiments_->StreamLogs(c, request); },
                                  on_batch));
}

}  // namespace toda::client
