// Fuzzes the trainer's side of the data plane: arbitrary bytes as the
// BatchChunk messages of one step (each a varint length, then the message),
// reassembled by tensor_wire.h (chunk positions, every tensor's dtype, shape
// and byte count, the per-name concatenation) and decoded by
// frame_batch_wire.h (the frame batch's header, keys, lengths and each
// sample's CRC-checked canonical bytes). Everything a malformed stream can
// cause is std::invalid_argument.
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <google/protobuf/io/coded_stream.h>

#include "augment/data/frame.h"
#include "augment/pipeline_sample_codec.h"
#include <google/protobuf/stubs/logging.h>

#include "toda/v1/data_plane.pb.h"
#include "worker/frame_batch_wire.h"
#include "worker/tensor_wire.h"

namespace {

using namespace toda;

std::vector<v1::BatchChunk> read_chunks(const std::uint8_t* data, std::size_t size) {
  std::vector<v1::BatchChunk> chunks;
  google::protobuf::io::CodedInputStream in(data, static_cast<int>(size));
  std::uint32_t length = 0;
  while (chunks.size() < 64 && in.ReadVarint32(&length)) {
    const auto limit = in.PushLimit(static_cast<int>(length));
    v1::BatchChunk chunk;
    if (!chunk.ParseFromCodedStream(&in) || !in.ConsumedEntireMessage()) break;
    in.PopLimit(limit);
    chunks.push_back(std::move(chunk));
  }
  return chunks;
}

void add_tensor(v1::BatchChunk& chunk, const std::string& name, v1::DType dtype, std::vector<std::int64_t> shape,
                const std::string& bytes) {
  auto* t = chunk.add_tensors();
  t->set_name(name);
  t->mutable_tensor()->set_dtype(dtype);
  for (auto d : shape) t->mutable_tensor()->add_shape(d);
  t->mutable_tensor()->set_data(bytes);
}

std::string int64s(const std::vector<std::int64_t>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(std::int64_t));
}

void write_seeds(const std::string& dir) {
  data::Frame frame;
  frame.frame_id = "seed";
  frame.points.xyzi.resize(3, 4);
  frame.points.xyzi << 1, 2, 3, 4, 5, 6, 0.5f, 0.25f, 0.125f, 0.1f, 0.2f, 0.3f;
  const std::string view = augment::encode_sample(augment::make_sample(frame, augment::Origin::kSource));
  const auto n = static_cast<std::int64_t>(view.size());
  std::filesystem::create_directories(dir);
  // One chunk, one sample with a second view.
  {
    v1::BatchChunk c;
    c.set_step(7);
    c.set_chunk_count(1);
    add_tensor(c, "header", v1::DTYPE_INT64, {3}, int64s({1, 40, 7}));
    add_tensor(c, "keys", v1::DTYPE_INT64, {1, 2}, int64s({2, 11}));
    add_tensor(c, "lengths", v1::DTYPE_INT64, {1, 2}, int64s({n, n}));
    add_tensor(c, "payload", v1::DTYPE_UINT8, {2 * n}, view + view);
    std::string out;
    google::protobuf::io::StringOutputStream s(&out);
    {
      google::protobuf::io::CodedOutputStream o(&s);
      o.WriteVarint32(static_cast<std::uint32_t>(c.ByteSizeLong()));
      c.SerializeToCodedStream(&o);
    }
    std::ofstream(dir + "/one-chunk.bin", std::ios::binary) << out;
  }
  // Two chunks: the payload split along dim 0.
  {
    v1::BatchChunk a, b;
    a.set_step(3);
    a.set_chunk_count(2);
    b.set_step(3);
    b.set_chunk_index(1);
    b.set_chunk_count(2);
    add_tensor(a, "header", v1::DTYPE_INT64, {3}, int64s({2, 10, 3}));
    add_tensor(a, "keys", v1::DTYPE_INT64, {1, 2}, int64s({0, 5}));
    add_tensor(a, "lengths", v1::DTYPE_INT64, {1, 2}, int64s({n, 0}));
    add_tensor(a, "payload", v1::DTYPE_UINT8, {n / 2}, view.substr(0, n / 2));
    add_tensor(b, "payload", v1::DTYPE_UINT8, {n - n / 2}, view.substr(n / 2));
    std::string out;
    google::protobuf::io::StringOutputStream s(&out);
    {
      google::protobuf::io::CodedOutputStream o(&s);
      for (const auto* c : {&a, &b}) {
        o.WriteVarint32(static_cast<std::uint32_t>(c->ByteSizeLong()));
        c->SerializeToCodedStream(&o);
      }
    }
    std::ofstream(dir + "/two-chunks.bin", std::ios::binary) << out;
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(nullptr);  // invalid UTF-8 in a string field: the parse fails, quietly
  if (const char* dir = std::getenv("TODA_FUZZ_WRITE_SEEDS")) {
    write_seeds(dir);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::vector<v1::BatchChunk> chunks = read_chunks(data, size);
  try {
    const worker::WireBatch batch = worker::assemble_wire_batch(chunks);
    // Materialise each tensor as the trainer does (one buffer per name).
    std::vector<std::string> buffers;
    buffers.reserve(batch.size());
    std::vector<std::pair<std::string, worker::TensorBytes>> tensors;
    for (const auto& [name, view] : batch) {
      std::uint64_t numel = 1;
      for (auto d : view.shape) numel *= static_cast<std::uint64_t>(d);
      if (numel * worker::wire_element_size(view.dtype) != view.byte_size()) std::abort();
      buffers.emplace_back(view.byte_size(), '\0');
      view.copy_to(buffers.back().data());
      tensors.emplace_back(name, worker::TensorBytes{view.dtype, view.shape, buffers.back().data()});
    }
    const worker::FrameBatch decoded = worker::decode_frame_batch_bytes(tensors);
    for (const auto& s : decoded.samples) {
      if (s.views.view.points.xyzi.cols() != 4) std::abort();
    }
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
