// Greedy non-maximum suppression of rotated boxes by their bird's-eye-view
// IoU, on the CPU and on CUDA (OpenPCDet's iou3d_nms nms_gpu).
//
// Guarantees:
//  - Boxes are visited in descending score order (ties: lower index first).
//    A box is kept unless a kept box before it overlaps it with a BEV IoU
//    strictly greater than iou_threshold.
//  - The IoU is exact up to rounding: the intersection of the two rotated
//    rectangles by convex polygon clipping, in double precision, over the
//    union of their areas; boxes with zero area overlap nothing.
//  - CPU and CUDA keep the same boxes: the CPU uses toda::data::bev_iou and
//    the kernel the same clipping steps, both in double, so that only
//    rounding in the last bits (far below any threshold's resolution) can
//    differ. The CUDA path computes the pairwise suppression bitmask on the
//    GPU (blocks of 64 x 64 box pairs, one thread per row box, one 64-bit word
//    per row and column block) and runs the greedy pass on the host.
//  - Bad input (wrong shapes, non-finite values, boxes and scores on
//    different devices) throws std::invalid_argument.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>

namespace toda::model {

// boxes: float [N, >=7] (x, y, z, dx, dy, dz, heading, ...); scores: [N],
// same device. Returns int64 indices into boxes, in descending score order,
// at most max_keep of them (all when max_keep < 0), on boxes' device.
at::Tensor rotated_nms(const at::Tensor& boxes, const at::Tensor& scores, double iou_threshold,
                       std::int64_t max_keep = -1);

// The [N, M] float64 matrix of BEV IoUs between boxes a [N, >=7] and b
// [M, >=7], computed on the CPU.
at::Tensor rotated_bev_iou(const at::Tensor& a, const at::Tensor& b);

}  // namespace toda::model
