#include "worker/log_shipper.h"

#include <spdlog/sinks/base_sink.h>
#include <spdlog/spdlog.h>

#include "worker/worker_session.h"

namespace toda::worker {

namespace {

constexpr int kMaxLinesPerCall = 1000;
constexpr std::chrono::milliseconds kSendDeadline{5000};
constexpr std::chrono::milliseconds kFinalDeadline{2000};

}  // namespace

// Copies every line it sees into the shipper's queue until detached. It
// stays in the logger afterwards (a logger's sink list is not safe to edit
// while other threads log), doing nothing.
class LogShipper::Sink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  explicit Sink(LogShipper& shipper) : shipper_(&shipper) {}
  void detach() {
    std::lock_guard<std::mutex> lock(mutex_);  // base_sink's: no sink_it_ runs meanwhile
    shipper_ = nullptr;
  }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    if (!shipper_) return;
    v1::LogLine line;
    line.set_time_unix_ms(
        std::chrono::duration_cast<std::chrono::milliseconds>(msg.time.time_since_epoch()).count());
    const auto level = spdlog::level::to_string_view(msg.level);
    line.set_level(std::string(level.data(), level.size()));
    line.set_text(std::string(msg.payload.data(), msg.payload.size()));
    shipper_->enqueue(std::move(line));
  }
  void flush_() override {}

 private:
  LogShipper* shipper_;
};

LogShipper::LogShipper(WorkerSession& session, LogShipperOptions options, std::shared_ptr<spdlog::logger> logger)
    : session_(session), options_(options), logger_(logger ? std::move(logger) : spdlog::default_logger()) {
  sink_ = std::make_shared<Sink>(*this);
  logger_->sinks().push_back(sink_);
  thread_ = std::thread([this] { run(); });
}

LogShipper::~LogShipper() {
  sink_->detach();
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
  // One last, short try: the lines of the assignment that just ended.
  std::lock_guard<std::mutex> send(send_mu_);
  while (send_one_batch(kFinalDeadline)) {
    std::lock_guard<std::mutex> lock(mu_);
    if (queue_.empty()) break;
  }
}

void LogShipper::set_assignment(const std::string& assignment_id) {
  std::lock_guard<std::mutex> lock(mu_);
  assignment_id_ = assignment_id;
}

std::int64_t LogShipper::dropped() const {
  std::lock_guard<std::mutex> lock(mu_);
  return dropped_total_;
}

void LogShipper::enqueue(v1::LogLine line) {
  std::lock_guard<std::mutex> lock(mu_);
  if (assignment_id_.empty()) return;
  if (queue_.size() >= options_.max_queued_lines) {
    ++dropped_total_;
    ++dropped_unreported_;
    return;
  }
  queue_.push_back({assignment_id_, std::move(line)});
}

void LogShipper::flush() {
  std::lock_guard<std::mutex> send(send_mu_);
  while (send_one_batch(kSendDeadline)) {
    std::lock_guard<std::mutex> lock(mu_);
    if (queue_.empty()) break;
  }
}

void LogShipper::run() {
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopping_) {
    wake_.wait_for(lock, options_.flush_interval, [this] { return stopping_; });
    if (stopping_ || queue_.empty()) continue;
    lock.unlock();
    flush();
    lock.lock();
  }
}

bool LogShipper::send_one_batch(std::chrono::milliseconds deadline) {
  v1::SendLogsRequest request;
  std::size_t taken = 0;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (queue_.empty()) return true;
    request.set_assignment_id(queue_.front().assignment_id);
    for (const auto& q : queue_) {
      if (q.assignment_id != request.assignment_id() || taken == kMaxLinesPerCall) break;
      *request.add_lines() = q.line;
      ++taken;
    }
    request.set_dropped_lines(dropped_unreported_);
  }
  const grpc::Status status = session_.send_logs(request, deadline);
  const auto code = status.error_code();
  if (code == grpc::StatusCode::UNAVAILABLE || code == grpc::StatusCode::DEADLINE_EXCEEDED ||
      code == grpc::StatusCode::RESOURCE_EXHAUSTED) {
    return false;  // kept for the next try
  }
  std::lock_guard<std::mutex> lock(mu_);
  // Sent, or refused for good (the assignment or its experiment is gone):
  // either way these lines are done with.
  queue_.erase(queue_.begin(), queue_.begin() + static_cast<std::ptrdiff_t>(taken));
  dropped_unreported_ -= request.dropped_lines();
  return true;
}

}  // namespace toda::worker
