// The data plane of a training stage, both ends in one process over real
// gRPC on loopback: the frame batch wire form (round trip through the
// chunker, malformed input), the augmenter's contract batches, and trainer
// ranks reading them through StreamedSampleSource in the sample-order
// contract, with several augmenters per rank, back-pressure, broken
// contracts (another seed, another stage, nobody serving) and cancellation.
#include <gtest/gtest.h>

#include <atomic>
#include <limits>
#include <thread>

#include "proto/rpc_host.h"
#include "server/principals.h"
#include "worker/augmenter_data_plane.h"
#include "worker/contract_batch_source.h"
#include "worker/data_plane_service.h"
#include "worker/frame_batch_codec.h"
#include "worker/stages/sample_order.h"
#include "worker/streamed_sample_source.h"

namespace toda::worker {
namespace {

constexpr int kStage = 1;  // toda.v1.STAGE_TARGETMIX

data::Frame make_frame(std::uint64_t epoch, std::uint64_t index, int view) {
  data::Frame f;
  f.dataset = data::DatasetKind::kNuScenes;
  f.frame_id = "e" + std::to_string(epoch) + "_i" + std::to_string(index) + "_v" + std::to_string(view);
  f.sensor = "hdl32e";
  const int n = 5 + static_cast<int>((index * 7 + epoch * 3 + static_cast<std::uint64_t>(view)) % 11);
  f.points.xyzi.resize(n, 4);
  for (int i = 0; i < n; ++i)
    f.points.xyzi.row(i) << 0.5f * i + index, -0.25f * i + epoch, 0.1f * view, 0.01f * i;
  data::Box3D box;
  box.center = {1.0 + index, 2.0, 0.5};
  box.size = {4.0, 1.8, 1.5};
  box.heading = 0.1 * static_cast<double>(epoch);
  box.num_points = n;
  f.boxes.push_back(box);
  return f;
}

// A deterministic source whose frames name their key.
class KeyedSource : public stages::SampleSource {
 public:
  KeyedSource(std::size_t size, bool two_views) : size_(size), two_views_(two_views) {}
  std::size_t size() const override { return size_; }
  data::Frame sample(std::uint64_t epoch, std::uint64_t index) const override {
    if (index >= size_) throw std::out_of_range("index");
    return make_frame(epoch, index, 0);
  }
  stages::SampleViews sample_views(std::uint64_t epoch, std::uint64_t index) const override {
    stages::SampleViews v{sample(epoch, index), std::nullopt};
    if (two_views_) v.second_view = make_frame(epoch, index, 1);
    return v;
  }

 private:
  std::size_t size_;
  bool two_views_;
};

void expect_same_frame(const data::Frame& a, const data::Frame& b) {
  EXPECT_EQ(a.frame_id, b.frame_id);
  EXPECT_EQ(a.dataset, b.dataset);
  EXPECT_EQ(a.sensor, b.sensor);
  ASSERT_EQ(a.points.size(), b.points.size());
  EXPECT_TRUE(a.points.xyzi == b.points.xyzi) << a.frame_id;
  ASSERT_EQ(a.boxes.size(), b.boxes.size());
  for (std::size_t i = 0; i < a.boxes.size(); ++i) {
    EXPECT_EQ(a.boxes[i].center, b.boxes[i].center);
    EXPECT_EQ(a.boxes[i].heading, b.boxes[i].heading);
    EXPECT_EQ(a.boxes[i].num_points, b.boxes[i].num_points);
  }
}

FrameBatch three_samples() {
  FrameBatch b;
  b.stage = kStage;
  b.dataset_size = 40;
  b.step = 7;
  KeyedSource two(40, true), one(40, false);
  b.samples.push_back({2, 11, two.sample_views(2, 11)});
  b.samples.push_back({2, 3, one.sample_views(2, 3)});
  b.samples.push_back({2, 39, two.sample_views(2, 39)});
  return b;
}

TEST(FrameBatchCodec, RoundTripsThroughTheChunker) {
  const FrameBatch batch = three_samples();
  for (std::int64_t chunk_bytes : {std::int64_t{64}, std::int64_t{4 << 20}}) {
    const auto chunks = chunk_batch(batch.step, encode_frame_batch(batch), chunk_bytes);
    if (chunk_bytes == 64) {
      EXPECT_GT(chunks.size(), 10u);
    }
    const FrameBatch back = decode_frame_batch(assemble_batch(chunks));
    EXPECT_EQ(back.stage, kStage);
    EXPECT_EQ(back.dataset_size, 40u);
    EXPECT_EQ(back.step, 7);
    ASSERT_EQ(back.samples.size(), 3u);
    for (std::size_t i = 0; i < 3; ++i) {
      EXPECT_EQ(back.samples[i].epoch, batch.samples[i].epoch);
      EXPECT_EQ(back.samples[i].index, batch.samples[i].index);
      expect_same_frame(back.samples[i].views.view, batch.samples[i].views.view);
      ASSERT_EQ(back.samples[i].views.second_view.has_value(), batch.samples[i].views.second_view.has_value());
      if (batch.samples[i].views.second_view)
        expect_same_frame(*back.samples[i].views.second_view, *batch.samples[i].views.second_view);
    }
  }
}

at::Tensor& tensor_of(NamedTensors& t, const std::string& name) {
  for (auto& [n, x] : t)
    if (n == name) return x;
  throw std::logic_error(name);
}

void expect_rejected(NamedTensors tensors, const std::string& needle) {
  try {
    decode_frame_batch(tensors);
    ADD_FAILURE() << "expected a rejection mentioning '" << needle << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(FrameBatchCodec, RejectsMalformedBatches) {
  const NamedTensors good = encode_frame_batch(three_samples());
  NamedTensors missing(good.begin() + 1, good.end());
  expect_rejected(missing, "no tensor 'header'");
  NamedTensors wrong_dtype = good;
  tensor_of(wrong_dtype, "keys") = tensor_of(wrong_dtype, "keys").to(at::kFloat);
  expect_rejected(wrong_dtype, "'keys' has dtype");
  NamedTensors truncated = good;
  tensor_of(truncated, "payload") = tensor_of(truncated, "payload").narrow(0, 0, 100).clone();
  expect_rejected(truncated, "runs past the payload");
  NamedTensors corrupted = good;
  at::Tensor payload = tensor_of(corrupted, "payload").clone();
  payload.data_ptr<std::uint8_t>()[60] ^= 0x5a;
  tensor_of(corrupted, "payload") = payload;
  expect_rejected(corrupted, "frame batch sample 0");
  // A negative second-view length used to be read as "no second view".
  NamedTensors negative = good;
  at::Tensor lengths = tensor_of(negative, "lengths").clone();
  ASSERT_EQ(lengths[1][1].item<std::int64_t>(), 0);  // sample 1 has one view
  lengths[1][1] = -5;
  tensor_of(negative, "lengths") = lengths;
  expect_rejected(negative, "sample 1's second view length -5 runs past the payload");
  NamedTensors extra = good;
  tensor_of(extra, "payload") = at::cat({tensor_of(extra, "payload"), tensor_of(extra, "payload").narrow(0, 0, 3)});
  expect_rejected(extra, "payload bytes left over");
}

TEST(ContractBatchSource, BuildsEachRanksSliceOfTheStep) {
  auto source = std::make_shared<KeyedSource>(10, false);
  ContractBatchOptions o;
  o.stage = kStage;
  o.global_batch = 4;
  o.seed = 9;
  o.epochs = 2;
  o.threads = 3;
  const ContractBatchSource batches(source, o);
  EXPECT_EQ(batches.steps_per_epoch(), 2);  // floor(10 / 4)
  EXPECT_EQ(batches.total_steps(), 4);
  for (int rank = 0; rank < 2; ++rank) {
    const FrameBatch b = decode_frame_batch(batches.batch(3, rank, 2));
    const auto want = stages::rank_batch_indices(9, 1, 1, {10, 4, rank, 2});
    ASSERT_EQ(b.samples.size(), 2u);
    for (std::size_t i = 0; i < 2; ++i) {
      EXPECT_EQ(b.samples[i].epoch, 1u);
      EXPECT_EQ(b.samples[i].index, want[i]);
      expect_same_frame(b.samples[i].views.view, source->sample(1, want[i]));
    }
  }
  // The same key gives the same bytes.
  NamedTensors first = batches.batch(2, 1, 2), again = batches.batch(2, 1, 2);
  EXPECT_TRUE(at::equal(tensor_of(first, "payload"), tensor_of(again, "payload")));
  EXPECT_THROW(batches.batch(4, 0, 2), std::invalid_argument);
  EXPECT_THROW(batches.batch(-1, 0, 2), std::invalid_argument);
  EXPECT_THROW(batches.batch(0, 0, 3), std::invalid_argument);  // 4 % 3 != 0
  o.global_batch = 11;
  EXPECT_THROW(ContractBatchSource(source, o), std::invalid_argument);  // not one full batch
}

// An augmenter on loopback serving one stage.
struct Augmenter {
  Augmenter(std::shared_ptr<const stages::SampleSource> source, ContractBatchOptions o,
            std::vector<ServedStage::Share> ranks,
            int world, const std::string& experiment = "exp-1")
      : plane(&metrics) {
    host = std::make_unique<rpc::RpcHost>(rpc::RpcHostOptions{}, std::vector<grpc::Service*>{&plane});
    batches = std::make_shared<ContractBatchSource>(std::move(source), o);
    plane.serve({experiment, world, std::move(ranks), 2, 0, batches});
  }
  AugmenterMetrics metrics;
  AugmenterDataPlane plane;
  std::shared_ptr<ContractBatchSource> batches;
  std::unique_ptr<rpc::RpcHost> host;
};

ContractBatchOptions contract(int global_batch, std::uint64_t seed, int epochs, bool two_views = false) {
  ContractBatchOptions o;
  o.stage = kStage;
  o.global_batch = global_batch;
  o.seed = seed;
  o.epochs = epochs;
  o.two_views = two_views;
  return o;
}

StreamedSourceOptions reader(std::vector<std::string> endpoints, int rank, int world, int global_batch,
                             std::uint64_t seed, int epochs) {
  StreamedSourceOptions o;
  o.experiment_id = "exp-1";
  o.stage = kStage;
  o.endpoints = std::move(endpoints);
  o.rank = rank;
  o.world_size = world;
  o.global_batch = global_batch;
  o.seed = seed;
  o.epochs = epochs;
  o.block_steps = 2;
  o.max_steps_ahead = 2;
  o.connect_timeout = std::chrono::milliseconds(3000);
  o.sample_timeout = std::chrono::milliseconds(10000);
  return o;
}

TEST(StreamedSampleSource, TwoRanksReadTheContractOrderFromTwoAugmenters) {
  auto source = std::make_shared<KeyedSource>(13, true);
  const int G = 4, W = 2, epochs = 2;
  const std::uint64_t seed = 21;
  // a is rank 0's first augmenter and rank 1's only one; b is rank 0's second.
  Augmenter a(source, contract(G, seed, epochs, true), {{0, 0, 2}, {1, 0, 1}}, W);
  Augmenter b(source, contract(G, seed, epochs, true), {{0, 1, 2}}, W);
  // Rank 0 shares its steps between both augmenters; rank 1 reads from one.
  StreamedSampleSource rank0(reader({a.host->target(), b.host->target()}, 0, W, G, seed, epochs));
  StreamedSampleSource rank1(reader({a.host->target()}, 1, W, G, seed, epochs));
  EXPECT_EQ(rank0.size(), 13u);
  EXPECT_EQ(rank0.end_step(), 6);  // 3 steps per epoch
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_LE(rank0.stats().batches, 2);  // back-pressure: max_steps_ahead before anything is consumed
  EXPECT_LE(rank0.stats().buffered_samples, 2 * G / W);

  for (std::int64_t step = 0; step < 6; ++step) {
    const auto epoch = static_cast<std::uint64_t>(step / 3);
    for (int r = 0; r < W; ++r) {
      StreamedSampleSource& s = r == 0 ? rank0 : rank1;
      for (auto index : stages::rank_batch_indices(seed, epoch, step % 3, {13, G, r, W})) {
        const stages::SampleViews v = s.sample_views(epoch, index);
        expect_same_frame(v.view, source->sample(epoch, index));
        ASSERT_TRUE(v.second_view.has_value());
        expect_same_frame(*v.second_view, make_frame(epoch, index, 1));
      }
      EXPECT_LE(s.stats().buffered_samples, 2 * G / W);
    }
  }
  EXPECT_EQ(rank0.stats().batches, 6);
  EXPECT_EQ(rank1.stats().batches, 6);
  EXPECT_GT(rank0.stats().bytes, 0);
  EXPECT_EQ(rank0.stats().buffered_samples, 0);
  // The augmenter records a step once its Write returned, which may be just after the trainer read it.
  for (int i = 0; i < 100 && !(a.plane.sent_all() && b.plane.sent_all()); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_TRUE(a.plane.sent_all());
  EXPECT_TRUE(b.plane.sent_all());
  // Blocks of 2 steps: a streamed rank 0's steps 0, 1, 4, 5 and all 6 of rank 1's; b rank 0's 2, 3.
  EXPECT_EQ(a.metrics.batches->Value(), 10.0);
  EXPECT_EQ(b.metrics.batches->Value(), 2.0);
  EXPECT_GT(a.metrics.stream_bytes->Value(), 0.0);
}

TEST(StreamedSampleSource, AnAugmenterWithAnotherSeedBreaksTheContract) {
  auto source = std::make_shared<KeyedSource>(12, false);
  Augmenter a(source, contract(4, /*seed=*/1, 1), {{0, 0, 1}}, 1);
  try {
    StreamedSampleSource s(reader({a.host->target()}, 0, 1, 4, /*seed=*/2, 1));
    ADD_FAILURE() << "expected the contract check to fail";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("broke the sample order at step 0"), std::string::npos) << e.what();
  }
}

TEST(StreamedSampleSource, AnotherStageBreaksTheContract) {
  auto source = std::make_shared<KeyedSource>(12, false);
  auto o = contract(4, 1, 1);
  o.stage = 3;
  Augmenter a(source, o, {{0, 0, 1}}, 1);
  try {
    StreamedSampleSource s(reader({a.host->target()}, 0, 1, 4, 1, 1));
    ADD_FAILURE() << "expected the stage check to fail";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("stage 3 (expected 1)"), std::string::npos) << e.what();
  }
}

TEST(StreamedSampleSource, NobodyServingIsAClearErrorAfterTheConnectTimeout) {
  auto source = std::make_shared<KeyedSource>(12, false);
  Augmenter a(source, contract(4, 1, 1), {{0, 0, 1}}, 1);
  a.plane.clear();
  auto o = reader({a.host->target()}, 0, 1, 4, 1, 1);
  o.connect_timeout = std::chrono::milliseconds(600);
  try {
    StreamedSampleSource s(o);
    ADD_FAILURE() << "expected a timeout";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("serves no stage"), std::string::npos) << e.what();
  }
  o.endpoints.clear();
  EXPECT_THROW(StreamedSampleSource{o}, std::invalid_argument);
}

// An aborted assignment: the source stops reopening a stream that nobody
// serves as soon as `cancelled` answers true, long before connect_timeout.
TEST(StreamedSampleSource, CancellingStopsTheReconnectsAtOnce) {
  auto source = std::make_shared<KeyedSource>(12, false);
  Augmenter a(source, contract(4, 1, 1), {{0, 0, 1}}, 1);
  a.plane.clear();  // serves no stage: every StreamBatches call fails and is reopened
  auto o = reader({a.host->target()}, 0, 1, 4, 1, 1);
  o.connect_timeout = std::chrono::milliseconds(60000);
  o.cancel_poll = std::chrono::milliseconds(20);
  std::atomic<bool> aborted{false};
  o.cancelled = [&] { return aborted.load(); };
  std::thread abort_soon([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    aborted = true;
  });
  const auto start = std::chrono::steady_clock::now();
  try {
    StreamedSampleSource s(o);
    ADD_FAILURE() << "expected the cancellation to end the wait";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cancelled"), std::string::npos) << e.what();
  }
  abort_soon.join();
  // Half the connect timeout: the old code waited all of it.
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(30000));
}

// A step waiting for a sample that will not come (the augmenters of an
// aborted attempt stopped) is woken with a clear error, and the open
// streams are closed so that the destructor returns.
TEST(StreamedSampleSource, CancellingWakesAStepWaitingForASample) {
  auto source = std::make_shared<KeyedSource>(12, false);
  Augmenter a(source, contract(4, 7, 1), {{0, 0, 1}}, 1);
  auto o = reader({a.host->target()}, 0, 1, 4, 7, 1);
  o.sample_timeout = std::chrono::milliseconds(60000);
  o.cancel_poll = std::chrono::milliseconds(20);
  std::atomic<bool> aborted{false};
  o.cancelled = [&] { return aborted.load(); };
  StreamedSampleSource s(o);
  for (auto index : stages::rank_batch_indices(7, 0, 0, {12, 4, 0, 1})) s.sample_views(0, index);  // step 0 streams
  std::thread abort_soon([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    aborted = true;
  });
  const auto start = std::chrono::steady_clock::now();
  try {
    s.sample_views(5, 0);  // epoch 5 is never streamed
    ADD_FAILURE() << "expected the cancellation to wake the wait";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("(epoch 5, index 0): cancelled"), std::string::npos) << e.what();
  }
  abort_soon.join();
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(30000));
  s.stop();
  s.stop();  // idempotent
}

TEST(AugmenterDataPlane, RefusesRequestsOutsideItsStage) {
  auto source = std::make_shared<KeyedSource>(12, false);
  Augmenter a(source, contract(4, 1, 1), {{1, 0, 1}}, 2);
  auto stub = v1::DataPlane::NewStub(rpc::make_channel(a.host->target()));
  const auto code = [&](const std::string& experiment, int rank, int world, std::int64_t start, std::int64_t n) {
    v1::StreamBatchesRequest r;
    r.set_experiment_id(experiment);
    r.set_rank(rank);
    r.set_world_size(world);
    r.set_start_step(start);
    r.set_num_steps(n);
    grpc::ClientContext context;
    auto stream = stub->StreamBatches(&context, r);
    v1::BatchChunk chunk;
    int chunks = 0;
    while (stream->Read(&chunk)) ++chunks;
    const auto status = stream->Finish();
    if (!status.ok()) {
      EXPECT_EQ(chunks, 0);
    }
    return status.error_code();
  };
  EXPECT_EQ(code("exp-1", 1, 2, 0, 3), grpc::StatusCode::OK);
  EXPECT_EQ(code("exp-2", 1, 2, 0, 3), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(code("exp-1", 0, 2, 0, 3), grpc::StatusCode::INVALID_ARGUMENT);  // not its rank
  EXPECT_EQ(code("exp-1", 1, 4, 0, 3), grpc::StatusCode::INVALID_ARGUMENT);  // another world
  EXPECT_EQ(code("exp-1", 1, 2, 2, 5), grpc::StatusCode::OK);                // clamped to the stage's 3 steps
  EXPECT_EQ(code("exp-1", 1, 2, 3, 1), grpc::StatusCode::INVALID_ARGUMENT);  // starts past them
  // Extreme steps are refused without overflowing (total - start_step did).
  EXPECT_EQ(code("exp-1", 1, 2, std::numeric_limits<std::int64_t>::min(), 1), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(code("exp-1", 1, 2, std::numeric_limits<std::int64_t>::max(), 1), grpc::StatusCode::INVALID_ARGUMENT);
  for (int i = 0; i < 100 && !a.plane.sent_all(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_TRUE(a.plane.sent_all());
  a.plane.clear();
  EXPECT_EQ(code("exp-1", 1, 2, 0, 3), grpc::StatusCode::UNAVAILABLE);
}

TEST(AugmenterDataPlane, WithPrincipalsStreamsOnlyToWorkers) {
  const std::string yaml = "principals:\n"
                           "  - {name: alice, roles: [user], token_sha256: " + server::sha256_hex("alice-token") + "}\n"
                           "  - {name: gpu1, roles: [worker], token_sha256: " + server::sha256_hex("worker-token") + "}\n";
  AugmenterMetrics metrics;
  AugmenterDataPlane plane(&metrics, 4 << 20, 2,
                           std::make_shared<server::AccessPolicy>(
                               server::AccessPolicy{server::PrincipalDirectory::parse(yaml, "test principals")}));
  rpc::RpcHost host(rpc::RpcHostOptions{}, std::vector<grpc::Service*>{&plane});
  plane.serve({"exp-1", 2, {{1, 0, 1}}, 2, 0,
               std::make_shared<ContractBatchSource>(std::make_shared<KeyedSource>(12, false), contract(4, 1, 1))});
  const auto stream = [&](const std::string& token, int* chunks) {
    rpc::TransportSecurity security;
    security.bearer_token = token;
    auto stub = v1::DataPlane::NewStub(rpc::make_channel(host.target(), security));
    v1::StreamBatchesRequest r;
    r.set_experiment_id("exp-1");
    r.set_rank(1);
    r.set_world_size(2);
    r.set_num_steps(1);
    grpc::ClientContext context;
    auto reader = stub->StreamBatches(&context, r);
    v1::BatchChunk chunk;
    *chunks = 0;
    while (reader->Read(&chunk)) ++*chunks;
    return reader->Finish();
  };
  int chunks = 0;
  const auto user = stream("alice-token", &chunks);
  EXPECT_EQ(user.error_code(), grpc::StatusCode::PERMISSION_DENIED) << user.error_message();
  EXPECT_EQ(chunks, 0);
  EXPECT_EQ(stream("", &chunks).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(chunks, 0);
  const auto worker = stream("worker-token", &chunks);
  EXPECT_TRUE(worker.ok()) << worker.error_message();
  EXPECT_GT(chunks, 0);
}

}  // namespace
}  // namespace toda::worker
