// The wire form of one step's training samples on the data plane: what an
// augmentation worker streams to a trainer rank for a global step, as the
// named tensors of a toda.v1.BatchChunk sequence.
//
//   "header"   int64 [3]     stage (toda.v1.Stage), dataset size, global step
//   "keys"     int64 [n, 2]  (epoch, index) of each sample, in batch order
//   "lengths"  int64 [n, 2]  byte length of each sample's view and second
//                            view (0: no second view)
//   "payload"  uint8 [total] the views' canonical bytes
//                            (augment/pipeline_sample_codec.h), in order
//
// Guarantees: decode_frame_batch(encode_frame_batch(b)) == b, frame for
// frame (the Sample codec's bit-exact form, CRC-checked); a batch with a
// missing tensor, a wrong dtype or shape, lengths that do not add up to the
// payload, or a corrupted view throws std::invalid_argument naming what
// failed (the checks of frame_batch_wire.h, which the fuzz build runs on
// arbitrary bytes). Every tensor is split along dim 0 by the chunker and concatenated
// back, so any chunk size works.
#pragma once

#include <cstdint>
#include <vector>

#include "worker/batch_source.h"
#include "worker/frame_batch_wire.h"

namespace toda::worker {

NamedTensors encode_frame_batch(const FrameBatch& batch);
FrameBatch decode_frame_batch(const NamedTensors& tensors);

// Bytes the batch's tensors hold (for the stream-bytes metric).
std::int64_t tensor_bytes(const NamedTensors& tensors);

}  // namespace toda::worker
