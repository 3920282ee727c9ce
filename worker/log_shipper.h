// LogShipper: the lines a worker logs while it runs an assignment go to the
// coordinator (Workers.SendLogs), which keeps them with the attempt for
// `toda logs`.
//
// An spdlog sink on the default logger copies each line (its level, time
// and message) into a bounded queue, tagged with the assignment current at
// that moment (lines logged between assignments are not sent); a thread of
// its own sends the queue in batches every flush interval.
//
// Guarantees:
// - Logging never waits for the network: the sink only appends to the
//   queue under a short lock. A full queue drops the new line and counts
//   it; the count goes with the next batch (the coordinator adds it to the
//   experiment's dropped lines).
// - Lines are sent in the order they were logged, at most 1000 per call.
//   While the coordinator is unreachable they stay queued (up to the bound)
//   and go when it is back; a batch it refuses for good (the assignment is
//   gone, the experiment deleted) is dropped.
// - The destructor detaches the sink (it stays in the logger, inert), then makes one last attempt to send
//   what is queued (bounded by a short deadline) and stops the thread.
#pragma once

#include <spdlog/logger.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "toda/v1/workers.pb.h"

namespace toda::worker {

class WorkerSession;

struct LogShipperOptions {
  std::size_t max_queued_lines = 10000;
  std::chrono::milliseconds flush_interval{500};
};

class LogShipper {
 public:
  // Adds the sink to `logger` (spdlog's default logger when null; best
  // before other threads log) and starts the sending thread. `session` must
  // outlive the shipper.
  explicit LogShipper(WorkerSession& session, LogShipperOptions options = {},
                      std::shared_ptr<spdlog::logger> logger = nullptr);
  ~LogShipper();
  LogShipper(const LogShipper&) = delete;
  LogShipper& operator=(const LogShipper&) = delete;

  // Lines logged from now on belong to `assignment_id` (empty: to none).
  void set_assignment(const std::string& assignment_id);
  // Lines dropped because the queue was full, since construction.
  std::int64_t dropped() const;
  // Sends what is queued now (the thread does this every interval).
  void flush();

  // Called by the sink.
  void enqueue(v1::LogLine line);

 private:
  class Sink;
  struct Queued {
    std::string assignment_id;
    v1::LogLine line;
  };
  void run();
  // One SendLogs of the oldest lines of one assignment; false when the
  // coordinator could not be reached (the lines stay queued).
  bool send_one_batch(std::chrono::milliseconds deadline);

  WorkerSession& session_;
  LogShipperOptions options_;
  std::shared_ptr<spdlog::logger> logger_;
  std::shared_ptr<Sink> sink_;

  mutable std::mutex mu_;
  std::condition_variable wake_;
  std::deque<Queued> queue_;
  std::string assignment_id_;
  std::int64_t dropped_total_ = 0;
  std::int64_t dropped_unreported_ = 0;
  bool stopping_ = false;
  std::mutex send_mu_;  // one SendLogs at a time (the thread, flush())
  std::thread thread_;
};

}  // namespace toda::worker
