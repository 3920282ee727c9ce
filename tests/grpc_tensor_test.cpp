// A tensor goes through a real gRPC server on loopback and back, in a
// translation unit that includes LibTorch; and the data plane streams
// chunked batches and refuses malformed requests.
#include <ATen/ops/randn.h>
#include <gtest/gtest.h>
#include <grpcpp/health_check_service_interface.h>
#include <torch/types.h>

#include "proto/rpc_host.h"
#include "toda_test/echo.grpc.pb.h"
#include "worker/data_plane_reader.h"
#include "worker/data_plane_service.h"
#include "worker/synthetic_scan_source.h"
#include "server/principals.h"
#include "worker/tensor_codec.h"
#include "worker/tensor_wire.h"

#include <ATen/ops/cat.h>
#include <ATen/ops/ones.h>
#include <ATen/ops/zeros.h>

#include <limits>

namespace toda::worker {
namespace {

class EchoService final : public toda_test::TensorEcho::Service {
  grpc::Status Echo(grpc::ServerContext*, const v1::NamedTensor* request, v1::NamedTensor* reply) override {
    try {
      decode_tensor(request->tensor());  // the server validates what it receives
    } catch (const std::exception& e) {
      return {grpc::StatusCode::INVALID_ARGUMENT, e.what()};
    }
    *reply = *request;
    return grpc::Status::OK;
  }
};

TEST(GrpcTensor, TensorTravelsToTheServerAndBack) {
  EchoService echo;
  rpc::RpcHost host(rpc::RpcHostOptions{}, {&echo});
  auto stub = toda_test::TensorEcho::NewStub(rpc::make_channel(host.target()));

  const at::Tensor points = at::randn({50000, 4});  // 800 kB payload
  v1::NamedTensor request, reply;
  request.set_name("points");
  encode_tensor(points, request.mutable_tensor());
  grpc::ClientContext context;
  ASSERT_TRUE(stub->Echo(&context, request, &reply).ok());
  EXPECT_EQ(reply.name(), "points");
  EXPECT_TRUE(decode_tensor(reply.tensor()).equal(points));

  request.mutable_tensor()->mutable_data()->pop_back();  // corrupt: one byte short
  grpc::ClientContext bad_context;
  const grpc::Status status = stub->Echo(&bad_context, request, &reply);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("do not match shape"), std::string::npos);
}

TEST(GrpcTensor, ServerExposesHealth) {
  EchoService echo;
  rpc::RpcHost host(rpc::RpcHostOptions{}, {&echo});
  auto channel = rpc::make_channel(host.target());
  EXPECT_TRUE(channel->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(5)));
}

class DataPlaneTest : public ::testing::Test {
 protected:
  void SetUp() override {
    DataPlaneOptions options;
    options.experiment_id = "exp";
    options.max_chunk_bytes = 64 << 10;  // force many chunks per batch
    source_ = std::make_shared<SyntheticScanSource>(SyntheticScanOptions{});
    service_ = std::make_unique<DataPlaneService>(options, source_);
    host_ = std::make_unique<rpc::RpcHost>(rpc::RpcHostOptions{}, std::vector<grpc::Service*>{service_.get()});
  }
  v1::StreamBatchesRequest request(int rank, int world, int steps, const std::string& exp = "exp") {
    v1::StreamBatchesRequest r;
    r.set_experiment_id(exp);
    r.set_rank(rank);
    r.set_world_size(world);
    r.set_start_step(5);
    r.set_num_steps(steps);
    return r;
  }
  std::shared_ptr<SyntheticScanSource> source_;
  std::unique_ptr<DataPlaneService> service_;
  std::unique_ptr<rpc::RpcHost> host_;
};

TEST_F(DataPlaneTest, StreamsChunkedBatchesInStepOrder) {
  DataPlaneReader reader(rpc::make_channel(host_->target()), request(1, 2, 3));
  for (int i = 0; i < 3; ++i) {
    auto batch = reader.next();
    ASSERT_TRUE(batch.has_value());
    EXPECT_EQ(batch->step, 5 + i);
    const NamedTensors expected = source_->batch(5 + i, 1, 2);
    const at::Tensor points = tensor_named(batch->tensors, "points");
    const at::Tensor want = tensor_named(expected, "points");
    ASSERT_EQ(points.sizes(), want.sizes());
    // NaN points are part of the stream: compare with NaN == NaN.
    EXPECT_TRUE(points.isnan().equal(want.isnan()));
    EXPECT_TRUE(points.nan_to_num(0).equal(want.nan_to_num(0)));
    EXPECT_TRUE(tensor_named(batch->tensors, "labels").equal(tensor_named(expected, "labels")));
  }
  EXPECT_FALSE(reader.next().has_value());
}

TEST_F(DataPlaneTest, RefusesMalformedRequests) {
  {
    DataPlaneReader reader(rpc::make_channel(host_->target()), request(0, 1, 1, "other"));
    EXPECT_THROW(reader.next(), std::runtime_error);
  }
  {
    DataPlaneReader reader(rpc::make_channel(host_->target()), request(3, 2, 1));
    EXPECT_THROW(reader.next(), std::runtime_error);
  }
  {
    DataPlaneReader reader(rpc::make_channel(host_->target()), request(0, 1, 0));
    EXPECT_THROW(reader.next(), std::runtime_error);  // no length given, none configured
  }
}

TEST_F(DataPlaneTest, RefusesAStartWithNoStepsAfterIt) {
  // start_step + i used to overflow past INT64_MAX.
  auto r = request(0, 1, 2);
  r.set_start_step(std::numeric_limits<std::int64_t>::max());
  DataPlaneReader reader(rpc::make_channel(host_->target()), r);
  EXPECT_THROW(reader.next(), std::runtime_error);
}

// The augmenters' data plane with principals: only workers (and admins) stream.
class DataPlaneAccessTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string yaml =
        "principals:\n"
        "  - {name: alice, roles: [user], token_sha256: " + server::sha256_hex("alice-token") + "}\n"
        "  - {name: gpu1, roles: [worker], token_sha256: " + server::sha256_hex("worker-token") + "}\n"
        "  - {name: ops, roles: [admin], token_sha256: " + server::sha256_hex("admin-token") + "}\n";
    DataPlaneOptions options;
    options.experiment_id = "exp";
    options.access = std::make_shared<server::AccessPolicy>(
        server::AccessPolicy{server::PrincipalDirectory::parse(yaml, "test principals")});
    source_ = std::make_shared<SyntheticScanSource>(SyntheticScanOptions{});
    service_ = std::make_unique<DataPlaneService>(options, source_);
    host_ = std::make_unique<rpc::RpcHost>(rpc::RpcHostOptions{}, std::vector<grpc::Service*>{service_.get()});
  }
  // The stream's status after reading it to the end, and the chunks read.
  grpc::Status stream(const std::string& token, int* chunks) {
    rpc::TransportSecurity security;
    security.bearer_token = token;
    auto stub = v1::DataPlane::NewStub(rpc::make_channel(host_->target(), security));
    v1::StreamBatchesRequest r;
    r.set_experiment_id("exp");
    r.set_world_size(1);
    r.set_num_steps(1);
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    auto reader = stub->StreamBatches(&context, r);
    v1::BatchChunk chunk;
    *chunks = 0;
    while (reader->Read(&chunk)) ++*chunks;
    return reader->Finish();
  }
  std::shared_ptr<SyntheticScanSource> source_;
  std::unique_ptr<DataPlaneService> service_;
  std::unique_ptr<rpc::RpcHost> host_;
};

TEST_F(DataPlaneAccessTest, ServesWorkersAndRefusesUsers) {
  int chunks = 0;
  const auto user = stream("alice-token", &chunks);
  EXPECT_EQ(user.error_code(), grpc::StatusCode::PERMISSION_DENIED) << user.error_message();
  EXPECT_NE(user.error_message().find("alice"), std::string::npos) << user.error_message();
  EXPECT_EQ(chunks, 0);
  const auto anonymous = stream("", &chunks);
  EXPECT_EQ(anonymous.error_code(), grpc::StatusCode::UNAUTHENTICATED) << anonymous.error_message();
  EXPECT_EQ(chunks, 0);
  const auto unknown = stream("guessed-token", &chunks);
  EXPECT_EQ(unknown.error_code(), grpc::StatusCode::UNAUTHENTICATED) << unknown.error_message();
  const auto worker = stream("worker-token", &chunks);
  EXPECT_TRUE(worker.ok()) << worker.error_message();
  EXPECT_GT(chunks, 0);
  const auto admin = stream("admin-token", &chunks);
  EXPECT_TRUE(admin.ok()) << admin.error_message();
  EXPECT_GT(chunks, 0);
}

TEST(BatchChunks, AssemblyRejectsPartsThatDoNotConcatenate) {
  const auto two_parts = [](const at::Tensor& a, const at::Tensor& b) {
    std::vector<v1::BatchChunk> chunks(2);
    for (int i = 0; i < 2; ++i) {
      chunks[i].set_step(3);
      chunks[i].set_chunk_index(i);
      chunks[i].set_chunk_count(2);
      auto* named = chunks[i].add_tensors();
      named->set_name("x");
      encode_tensor(i == 0 ? a : b, named->mutable_tensor());
    }
    return chunks;
  };
  EXPECT_TRUE(assemble_batch(two_parts(at::ones({2, 3}), at::zeros({1, 3})))[0].second.equal(
      at::cat({at::ones({2, 3}), at::zeros({1, 3})})));
  // Another dtype in the second part (at::cat used to promote it silently).
  EXPECT_THROW(assemble_batch(two_parts(at::ones({2, 3}), at::zeros({1, 3}, at::kDouble))), std::invalid_argument);
  // Other trailing dimensions, and scalars (c10::Error before, not std::invalid_argument).
  EXPECT_THROW(assemble_batch(two_parts(at::ones({2, 3}), at::zeros({1, 4}))), std::invalid_argument);
  EXPECT_THROW(assemble_batch(two_parts(at::ones({2}).sum(), at::zeros({2}).sum())), std::invalid_argument);
  // A chunk count below 1 is refused as soon as the first chunk arrives.
  v1::BatchChunk zero;
  zero.set_chunk_count(0);
  EXPECT_THROW(check_chunk_position(zero, zero, 0), std::invalid_argument);
}

TEST(BatchChunks, AssemblyRejectsInconsistentChunks) {
  const NamedTensors batch = {{"points", at::randn({1000, 4})}};
  auto chunks = chunk_batch(7, batch, 4096);
  ASSERT_GT(chunks.size(), 2u);
  EXPECT_TRUE(tensor_named(assemble_batch(chunks), "points").equal(batch[0].second));

  auto missing = chunks;
  missing.pop_back();
  EXPECT_THROW(assemble_batch(missing), std::invalid_argument);
  auto shuffled = chunks;
  std::swap(shuffled[0], shuffled[1]);
  EXPECT_THROW(assemble_batch(shuffled), std::invalid_argument);
}

}  // namespace
}  // namespace toda::worker
