// The canonical byte form of an augmented Sample: what `toda augment --out`
// writes and what determinism is checked on. Two samples have the same
// bytes exactly when every field below is bit-identical.
//
// Layout (version 1, little-endian, no padding):
//   "TODASMPL"                          8 bytes
//   u32 version = 1
//   u8 dataset (0 kitti, 1 nuscenes, 2 waymo)
//   u8 labels (0 ground truth, 1 pseudo)
//   u8 channels: bit 0 ring, bit 1 time
//   u8 0
//   str frame_id, str sequence_id, str sensor   (u32 byte count + bytes)
//   i64 timestamp_us
//   f64 x 16 pose (4x4, column-major)
//   u64 N points
//   f32 x 4N xyzi (row-major); i16 x N ring (if bit 0); f32 x N time (if bit 1)
//   u8 x N point origin (augment::Origin)
//   u32 B boxes, each:
//     f64 x 7 (cx, cy, cz, dx, dy, dz, heading), u8 class (ObjectClass),
//     f32 score, i32 num_points, u8 origin, u8 has_velocity,
//     [f64 vx, f64 vy], str label, str id
//   u32 CRC-32 (zlib) of every byte before it
// The gradient is not stored (an augmented sample has consumed it).
//
// Guarantees: decode_sample(encode_sample(s)) == s field for field; a
// truncated, oversized or corrupted buffer (bad magic, version, CRC, enum
// value or length) throws toda::data::DatasetError naming `where` and the
// offset.
#pragma once

#include <string>

#include "augment/pipeline_sample.h"

namespace toda::augment {

std::string encode_sample(const Sample& sample);
Sample decode_sample(const std::string& bytes, const std::string& where = "sample");

// File helpers (DatasetError on I/O failure, naming the path).
void write_sample_file(const std::string& path, const Sample& sample);
Sample read_sample_file(const std::string& path);

// 64-bit FNV-1a of the bytes, for logs and quick comparisons.
std::uint64_t fingerprint(const std::string& bytes);

}  // namespace toda::augment
