// The checks a DataPlane service runs on a StreamBatchesRequest before it
// builds anything (data_plane_service.h's DataPlaneService and
// augmenter_data_plane.h's AugmenterDataPlane), without gRPC or LibTorch, so
// that the fuzz build (tests/fuzz/data_plane_request_fuzz.cpp) runs them on
// arbitrary bytes.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "toda/v1/data_plane.pb.h"

namespace toda::worker {

// What one augmenter serves right now.
struct StreamScope {
  std::string experiment_id;
  int world_size = 0;              // 0: any world size > 0
  std::vector<int> ranks;          // the ranks served; empty: every rank in [0, world size)
  std::int64_t total_steps = -1;   // the stage's steps (a request is clamped to them); < 0: unbounded
  std::int64_t default_num_steps = 0;  // sent for num_steps == 0 when the stage is unbounded
};

// A refused request: NOT_FOUND (another experiment) or INVALID_ARGUMENT.
class StreamRequestError : public std::invalid_argument {
 public:
  StreamRequestError(bool not_found, const std::string& message)
      : std::invalid_argument(message), not_found_(not_found) {}
  bool not_found() const { return not_found_; }

 private:
  bool not_found_;
};

struct StepRange {
  std::int64_t first = 0;
  std::int64_t count = 0;  // >= 1
};

// The steps to send, or StreamRequestError. Never overflows, whatever the
// request's integers.
StepRange check_stream_request(const v1::StreamBatchesRequest& request, const StreamScope& scope);

}  // namespace toda::worker
