// TFRecord framing, the container of the Waymo Open Dataset's files: a flat
// sequence of records, each
//
//   uint64 length (little-endian) | uint32 masked_crc32c(length bytes)
//   | length bytes of data        | uint32 masked_crc32c(data)
//
// Guarantees: every record handed out has had both CRCs checked (the one
// exception, TfRecordReader::read_prefix, says so). A bad CRC, a truncated
// header, a record longer than kMaxTfRecordBytes or a record running past
// the end of the input throws
// toda::data::DatasetError naming the file, the record index and the byte
// offset of the record's header. Nothing here loads a whole file: the
// reader works record by record, so multi-GB files are fine. parse_tfrecords
// is the pure in-memory form (same checks) used by tests and fuzzing.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

namespace toda::data::waymo {

inline constexpr std::size_t kTfRecordHeaderBytes = 12;  // length + masked CRC of it
inline constexpr std::size_t kTfRecordFooterBytes = 4;   // masked CRC of the data
// The most data bytes one record may have (a Waymo v1 Frame, camera images
// included, is a few MB). A longer record is refused from its header, before
// any of its data is read or memory is allocated for it, even when the file
// does hold that many bytes.
inline constexpr std::uint64_t kMaxTfRecordBytes = std::uint64_t{256} << 20;

// Where one record sits in its file.
struct TfRecordLocation {
  std::int64_t index = 0;    // 0-based record number in the file
  std::uint64_t offset = 0;  // byte offset of the record's header
  std::uint64_t length = 0;  // bytes of data
};

// Appends `data` framed as one record to `out`.
void append_tfrecord(std::string_view data, std::string* out);
inline std::string encode_tfrecord(std::string_view data) {
  std::string out;
  append_tfrecord(data, &out);
  return out;
}

// The data of every record in `bytes` (views into it), in order, with both
// CRCs of each checked. `name` is the file name used in error messages.
std::vector<std::string_view> parse_tfrecords(std::string_view bytes, const std::string& name);

// Reads a TFRecord file record by record. Not thread-safe; open one reader
// per thread (opening is cheap).
class TfRecordReader {
 public:
  // Opens `path`; throws DatasetError if it cannot be opened.
  explicit TfRecordReader(const std::string& path);
  ~TfRecordReader();
  TfRecordReader(const TfRecordReader&) = delete;
  TfRecordReader& operator=(const TfRecordReader&) = delete;

  const std::string& path() const { return path_; }
  std::uint64_t file_size() const { return file_size_; }

  // Reads the next record's header, checks the length CRC and that the whole
  // record fits in the file, and moves past the record without reading its
  // data. Returns false at the end of the file.
  bool next_location(TfRecordLocation* location);
  // Reads the next record's data, both CRCs checked. Returns false at the end.
  bool next(std::string* data, TfRecordLocation* location = nullptr);
  // Reads the record at `location` (from next_location) again, header and
  // data, and checks both CRCs. Does not move the sequential position.
  void read(const TfRecordLocation& location, std::string* data);
  // The first min(max_bytes, length) bytes of the record's data, WITHOUT the
  // data CRC check (it needs all of the data): for indexing only.
  void read_prefix(const TfRecordLocation& location, std::size_t max_bytes, std::string* data);

 private:
  void read_exact(std::uint64_t offset, void* out, std::size_t size, std::int64_t index, const char* what);

  std::string path_;
  std::FILE* file_ = nullptr;
  std::uint64_t file_size_ = 0;
  std::uint64_t position_ = 0;  // offset of the next record's header
  std::int64_t next_index_ = 0;
};

// Writes a TFRecord file. close() (or the destructor) flushes it; call
// close() to have write errors thrown rather than logged.
class TfRecordWriter {
 public:
  // Creates or truncates `path`; with `append`, extends an existing file.
  explicit TfRecordWriter(const std::string& path, bool append = false);
  ~TfRecordWriter();
  TfRecordWriter(const TfRecordWriter&) = delete;
  TfRecordWriter& operator=(const TfRecordWriter&) = delete;

  const std::string& path() const { return path_; }
  std::int64_t records_written() const { return records_; }

  void write(std::string_view data);
  void close();

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
  std::uint64_t offset_ = 0;
  std::int64_t records_ = 0;
};

}  // namespace toda::data::waymo
