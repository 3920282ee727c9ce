#include "worker/data_plane_request.h"

#include <algorithm>
#include <limits>

namespace toda::worker {

StepRange check_stream_request(const v1::StreamBatchesRequest& request, const StreamScope& scope) {
  if (request.experiment_id() != scope.experiment_id)
    throw StreamRequestError(true, "this augmenter serves experiment '" + scope.experiment_id + "', not '" +
                                       request.experiment_id() + "'");
  if (scope.world_size > 0 && request.world_size() != scope.world_size)
    throw StreamRequestError(false, "world size " + std::to_string(request.world_size()) + " differs from the stage's " +
                                        std::to_string(scope.world_size));
  if (request.world_size() <= 0 || request.rank() < 0 || request.rank() >= request.world_size())
    throw StreamRequestError(false, "rank " + std::to_string(request.rank()) + " is outside world_size " +
                                        std::to_string(request.world_size()));
  if (!scope.ranks.empty() && std::find(scope.ranks.begin(), scope.ranks.end(), request.rank()) == scope.ranks.end())
    throw StreamRequestError(false, "this augmenter does not serve rank " + std::to_string(request.rank()));
  if (request.start_step() < 0 || request.num_steps() < 0)
    throw StreamRequestError(false, "start_step and num_steps must be >= 0");
  StepRange range;
  range.first = request.start_step();
  if (scope.total_steps >= 0) {
    // Steps past the stage's end are clamped: a trainer learns the end from the first batch.
    if (range.first >= scope.total_steps)
      throw StreamRequestError(false, "start step " + std::to_string(range.first) + " is outside the stage's [0, " +
                                          std::to_string(scope.total_steps) + ")");
    const std::int64_t left = scope.total_steps - range.first;
    range.count = request.num_steps() > 0 ? std::min(request.num_steps(), left) : left;
  } else {
    range.count = request.num_steps() > 0 ? request.num_steps() : scope.default_num_steps;
    if (range.count <= 0) throw StreamRequestError(false, "num_steps is 0 and the stage sets no length");
    // first + count must stay representable: the services loop up to it.
    const std::int64_t room = std::numeric_limits<std::int64_t>::max() - range.first;
    if (room < 1) throw StreamRequestError(false, "start step " + std::to_string(range.first) + " has no steps after it");
    range.count = std::min(range.count, room);
  }
  return range;
}

}  // namespace toda::worker
