// Fuzzes toda.v1.DataPlane's StreamBatchesRequest as an augmenter receives
// it: arbitrary bytes parsed as the request, then data_plane_request.h's
// checks against a served stage (AugmenterDataPlane's scope: one world size,
// some ranks, a stage of known length) and an unbounded one
// (DataPlaneService's). An accepted request's step range must be non-empty,
// inside the stage and free of overflow.
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include <google/protobuf/stubs/logging.h>

#include "toda/v1/data_plane.pb.h"
#include "worker/data_plane_request.h"

namespace {

using namespace toda;

void check(const v1::StreamBatchesRequest& request, const worker::StreamScope& scope) {
  try {
    const worker::StepRange r = worker::check_stream_request(request, scope);
    if (r.first < 0 || r.count < 1 || r.count > std::numeric_limits<std::int64_t>::max() - r.first) std::abort();
    if (scope.total_steps >= 0 && r.first + r.count > scope.total_steps) std::abort();
    if (request.experiment_id() != scope.experiment_id) std::abort();
    if (request.rank() < 0 || request.rank() >= request.world_size()) std::abort();
  } catch (const worker::StreamRequestError&) {
  }
}

void write_seed(const std::string& dir, const std::string& name, const v1::StreamBatchesRequest& r) {
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/" + name + ".bin", std::ios::binary) << r.SerializeAsString();
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(nullptr);  // invalid UTF-8 in a string field: the parse fails, quietly
  if (const char* dir = std::getenv("TODA_FUZZ_WRITE_SEEDS")) {
    v1::StreamBatchesRequest r;
    r.set_experiment_id("exp-000001");
    r.set_rank(1);
    r.set_world_size(2);
    r.set_start_step(4);
    r.set_num_steps(8);
    write_seed(dir, "block", r);
    r.set_num_steps(0);
    write_seed(dir, "to-the-end", r);
    r.set_start_step(std::numeric_limits<std::int64_t>::max());
    r.set_num_steps(std::numeric_limits<std::int64_t>::max());
    write_seed(dir, "huge", r);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  v1::StreamBatchesRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  worker::StreamScope served;
  served.experiment_id = "exp-000001";
  served.world_size = 2;
  served.ranks = {1};
  served.total_steps = 100;
  check(request, served);
  worker::StreamScope unbounded;
  unbounded.experiment_id = "exp-000001";
  unbounded.default_num_steps = 0;
  check(request, unbounded);
  unbounded.default_num_steps = std::numeric_limits<std::int64_t>::max();
  check(request, unbounded);
  return 0;
}
