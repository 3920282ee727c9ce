#include "augment/data/waymo_tfrecord.h"

#include <gtest/gtest.h>

#include "tests/data/test_support.h"
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "augment/data/dataset.h"
#include "augment/data/waymo_crc32c.h"

namespace toda::data::waymo {
namespace {

namespace fs = std::filesystem;

class TempDir {
 public:
  TempDir() : path_(fs::temp_directory_path() / ("toda_waymo_tfrecord_" + std::to_string(::getpid()))) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void spit(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// Runs `f`, which must throw DatasetError; returns its message.
using testing_support::error_of;

const std::vector<std::string> kRecords = {"first", "", std::string(1000, 'x') + "tail", std::string("\0\1\2", 3)};

std::string encode_all() {
  std::string bytes;
  for (const auto& r : kRecords) append_tfrecord(r, &bytes);
  return bytes;
}

TEST(TfRecord, FramingIsLengthCrcDataCrc) {
  const std::string rec = encode_tfrecord("abc");
  ASSERT_EQ(rec.size(), 12u + 3u + 4u);
  EXPECT_EQ(rec.substr(0, 8), std::string("\x03\0\0\0\0\0\0\0", 8));  // uint64 LE length
  const auto le32 = [&](std::size_t at) {
    return static_cast<std::uint32_t>(static_cast<unsigned char>(rec[at])) |
           static_cast<std::uint32_t>(static_cast<unsigned char>(rec[at + 1])) << 8 |
           static_cast<std::uint32_t>(static_cast<unsigned char>(rec[at + 2])) << 16 |
           static_cast<std::uint32_t>(static_cast<unsigned char>(rec[at + 3])) << 24;
  };
  EXPECT_EQ(le32(8), mask_crc32c(crc32c(rec.data(), 8)));
  EXPECT_EQ(rec.substr(12, 3), "abc");
  EXPECT_EQ(le32(15), mask_crc32c(crc32c("abc")));
}

TEST(TfRecord, InMemoryRoundTrip) {
  const std::string bytes = encode_all();
  const auto views = parse_tfrecords(bytes, "mem");
  ASSERT_EQ(views.size(), kRecords.size());
  for (std::size_t i = 0; i < kRecords.size(); ++i) EXPECT_EQ(std::string(views[i]), kRecords[i]);
  EXPECT_TRUE(parse_tfrecords("", "mem").empty());
}

TEST(TfRecord, FileRoundTripSequentialAndRandomAccess) {
  TempDir dir;
  const std::string path = dir.file("a.tfrecord");
  {
    TfRecordWriter w(path);
    for (const auto& r : kRecords) w.write(r);
    EXPECT_EQ(w.records_written(), static_cast<std::int64_t>(kRecords.size()));
    w.close();
  }
  EXPECT_EQ(slurp(path), encode_all());  // the writer and the in-memory framing agree byte for byte

  TfRecordReader reader(path);
  std::vector<TfRecordLocation> locs;
  std::string data;
  TfRecordLocation loc;
  while (reader.next(&data, &loc)) {
    EXPECT_EQ(data, kRecords[static_cast<std::size_t>(loc.index)]);
    locs.push_back(loc);
  }
  ASSERT_EQ(locs.size(), kRecords.size());
  EXPECT_EQ(locs[1].offset, 12u + 5u + 4u);
  EXPECT_EQ(locs[2].length, 1004u);
  reader.read(locs[2], &data);  // random access after the sequential pass
  EXPECT_EQ(data, kRecords[2]);
  reader.read_prefix(locs[2], 3, &data);
  EXPECT_EQ(data, "xxx");
  reader.read_prefix(locs[0], 100, &data);
  EXPECT_EQ(data, "first");
}

TEST(TfRecord, AppendExtendsAFile) {
  TempDir dir;
  const std::string path = dir.file("b.tfrecord");
  TfRecordWriter(path).write("one");
  {
    TfRecordWriter w(path, /*append=*/true);
    w.write("two");
  }
  TfRecordReader reader(path);
  std::string a, b, c;
  ASSERT_TRUE(reader.next(&a));
  ASSERT_TRUE(reader.next(&b));
  EXPECT_FALSE(reader.next(&c));
  EXPECT_EQ(a + b, "onetwo");
}

TEST(TfRecord, BadDataCrcNamesFileRecordAndOffset) {
  std::string bytes = encode_all();
  const std::size_t second = 12 + 5 + 4, third = second + 12 + 0 + 4;
  bytes[third + 12 + 500] ^= 0x01;  // one bit inside record 2's data
  const std::string msg = error_of([&] { parse_tfrecords(bytes, "seg.tfrecord"); });
  EXPECT_NE(msg.find("seg.tfrecord"), std::string::npos) << msg;
  EXPECT_NE(msg.find("record 2"), std::string::npos) << msg;
  EXPECT_NE(msg.find("byte offset " + std::to_string(third)), std::string::npos) << msg;
  EXPECT_NE(msg.find("data CRC"), std::string::npos) << msg;

  TempDir dir;
  const std::string path = dir.file("bad.tfrecord");
  spit(path, bytes);
  TfRecordReader reader(path);
  std::string data;
  ASSERT_TRUE(reader.next(&data));
  ASSERT_TRUE(reader.next(&data));
  const std::string file_msg = error_of([&] { reader.next(&data); });
  EXPECT_NE(file_msg.find(path + ": record 2 (byte offset " + std::to_string(third) + "): data CRC mismatch"),
            std::string::npos)
      << file_msg;
  // Indexing alone (headers only) does not see a data error.
  TfRecordReader indexer(path);
  TfRecordLocation loc;
  int n = 0;
  while (indexer.next_location(&loc)) ++n;
  EXPECT_EQ(n, 4);
}

TEST(TfRecord, BadLengthCrc) {
  std::string bytes = encode_all();
  bytes[12 + 5 + 4 + 9] ^= 0x40;  // record 1's length CRC
  const std::string msg = error_of([&] { parse_tfrecords(bytes, "m"); });
  EXPECT_NE(msg.find("record 1"), std::string::npos) << msg;
  EXPECT_NE(msg.find("length CRC"), std::string::npos) << msg;
}

TEST(TfRecord, CorruptLengthWithValidCrcIsTruncation) {
  // A huge length whose CRC matches must not allocate or read out of bounds.
  std::string rec(12, '\0');
  for (int i = 0; i < 8; ++i) rec[static_cast<std::size_t>(i)] = static_cast<char>(0xFF);
  const std::uint32_t crc = mask_crc32c(crc32c(rec.data(), 8));
  for (int i = 0; i < 4; ++i) rec[static_cast<std::size_t>(8 + i)] = static_cast<char>(crc >> (8 * i));
  const std::string msg = error_of([&] { parse_tfrecords(rec + "abcd", "m"); });
  EXPECT_NE(msg.find("truncated record"), std::string::npos) << msg;
}

TEST(TfRecord, TruncatedFiles) {
  const std::string bytes = encode_all();
  TempDir dir;
  const std::string path = dir.file("t.tfrecord");
  // Cut inside the last record's header, data and footer.
  const std::size_t last = bytes.size() - (12 + 3 + 4);
  for (std::size_t cut : {last + 5, last + 13, bytes.size() - 1}) {
    const std::string part = bytes.substr(0, cut);
    const std::string msg = error_of([&] { parse_tfrecords(part, "m"); });
    EXPECT_NE(msg.find("record 3"), std::string::npos) << msg;
    EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
    spit(path, part);
    TfRecordReader reader(path);
    TfRecordLocation loc;
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(reader.next_location(&loc));
    const std::string file_msg = error_of([&] { reader.next_location(&loc); });
    EXPECT_NE(file_msg.find(path + ": record 3 (byte offset " + std::to_string(last) + "): truncated"),
              std::string::npos)
        << file_msg;
  }
}

// A record whose header announces more than kMaxTfRecordBytes is refused
// from its header, even when the file holds that many bytes: a 3 GB sparse
// file (truncate -s) whose second record claims 3 GB of data. The reader
// used to allocate and read all of it (then fail its CRC).
TEST(TfRecord, ARecordOverTheLimitIsRefusedBeforeItsDataIsRead) {
  TempDir dir;
  const std::string path = dir.file("huge.tfrecord");
  std::string bytes = encode_tfrecord("first");
  const std::uint64_t huge = std::uint64_t{3} << 30;
  std::string header(12, '\0');
  for (int i = 0; i < 8; ++i) header[static_cast<std::size_t>(i)] = static_cast<char>(huge >> (8 * i));
  const std::uint32_t crc = mask_crc32c(crc32c(header.data(), 8));
  for (int i = 0; i < 4; ++i) header[static_cast<std::size_t>(8 + i)] = static_cast<char>(crc >> (8 * i));
  const std::uint64_t offset = bytes.size();
  spit(path, bytes + header);
  fs::resize_file(path, offset + 12 + huge + 4);  // sparse: no disk, no data
  ASSERT_EQ(fs::file_size(path), offset + 12 + huge + 4);

  TfRecordReader reader(path);
  TfRecordLocation loc;
  std::string data;
  ASSERT_TRUE(reader.next(&data, &loc));
  EXPECT_EQ(data, "first");
  const std::string msg = error_of([&] { reader.next(&data, &loc); });
  EXPECT_NE(msg.find(path + ": record 1 (byte offset " + std::to_string(offset) + ")"), std::string::npos) << msg;
  EXPECT_NE(msg.find(std::to_string(huge) + " data bytes, more than the " + std::to_string(kMaxTfRecordBytes)),
            std::string::npos)
      << msg;
  EXPECT_LT(data.capacity(), std::size_t{1} << 20);  // nothing was allocated for it
  // Random access by a location from elsewhere is refused the same way.
  TfRecordLocation forged{1, offset, huge};
  const std::string again = error_of([&] { TfRecordReader(path).read(forged, &data); });
  EXPECT_NE(again.find("more than the"), std::string::npos) << again;
}

TEST(TfRecord, MissingFileIsADatasetError) {
  const std::string msg = error_of([] { TfRecordReader("/nonexistent/x.tfrecord"); });
  EXPECT_NE(msg.find("/nonexistent/x.tfrecord"), std::string::npos);
}

}  // namespace
}  // namespace toda::data::waymo
