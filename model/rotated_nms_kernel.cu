#include "model/rotated_nms_kernel.h"

#include <cuda_runtime.h>

namespace toda::model::cuda {
namespace {

// A box's BEV footprint, corners relative to its centre, counter-clockwise.
// The arithmetic mirrors toda::data::bev_iou (augment/data/geometry.cpp) so
// that the GPU and the CPU make the same decisions.
struct Footprint {
  double cx, cy;
  double rx[4], ry[4];
  double radius, area;
  bool valid;
};

struct Polygon {
  static constexpr int kMaxVertices = 16;
  double x[kMaxVertices];
  double y[kMaxVertices];
  int n;
};

__device__ Footprint make_footprint(const float* row) {
  Footprint f{};
  const double x = row[0], y = row[1], dx = row[3], dy = row[4], heading = row[6];
  f.valid = isfinite(x) && isfinite(y) && isfinite(dx) && isfinite(dy) && isfinite(heading) && dx >= 0 && dy >= 0;
  if (!f.valid) return f;
  const double hx = dx / 2, hy = dy / 2;
  const double c = cos(heading), s = sin(heading);
  const double lx[4] = {hx, -hx, -hx, hx};
  const double ly[4] = {hy, hy, -hy, -hy};
  for (int i = 0; i < 4; ++i) {
    f.rx[i] = c * lx[i] - s * ly[i];
    f.ry[i] = s * lx[i] + c * ly[i];
  }
  f.cx = x;
  f.cy = y;
  f.radius = hypot(hx, hy);
  f.area = dx * dy;
  f.valid = isfinite(f.area) && isfinite(f.radius);
  return f;
}

// Sutherland-Hodgman: the part of `in` on the left of the directed line a->b.
__device__ void clip_by_edge(const Polygon& in, double ax, double ay, double bx, double by, Polygon& out) {
  out.n = 0;
  if (in.n == 0) return;
  const double ex = bx - ax, ey = by - ay;
  double px = in.x[in.n - 1], py = in.y[in.n - 1];
  double s_prev = ex * (py - ay) - ey * (px - ax);
  for (int i = 0; i < in.n; ++i) {
    const double qx = in.x[i], qy = in.y[i];
    const double s_cur = ex * (qy - ay) - ey * (qx - ax);
    const bool in_prev = s_prev >= 0, in_cur = s_cur >= 0;
    if (in_prev != in_cur && out.n < Polygon::kMaxVertices) {
      const double t = fmin(fmax(s_prev / (s_prev - s_cur), 0.0), 1.0);
      out.x[out.n] = px + t * (qx - px);
      out.y[out.n] = py + t * (qy - py);
      ++out.n;
    }
    if (in_cur && out.n < Polygon::kMaxVertices) {
      out.x[out.n] = qx;
      out.y[out.n] = qy;
      ++out.n;
    }
    px = qx;
    py = qy;
    s_prev = s_cur;
  }
}

__device__ double polygon_area(const Polygon& p) {
  double twice = 0;
  for (int i = 0; i < p.n; ++i) {
    const int j = (i + 1) % p.n;
    twice += p.x[i] * p.y[j] - p.y[i] * p.x[j];
  }
  return fmax(0.0, twice / 2);
}

__device__ double bev_iou(const Footprint& a, const Footprint& b) {
  if (!a.valid || !b.valid || a.area <= 0 || b.area <= 0) return 0;
  const double ox = b.cx - a.cx, oy = b.cy - a.cy;
  if (ox * ox + oy * oy > (a.radius + b.radius) * (a.radius + b.radius)) return 0;
  Polygon buffers[2];
  Polygon* poly = &buffers[0];
  Polygon* scratch = &buffers[1];
  poly->n = 4;
  for (int i = 0; i < 4; ++i) {
    poly->x[i] = b.rx[i] + ox;
    poly->y[i] = b.ry[i] + oy;
  }
  for (int e = 0; e < 4 && poly->n > 0; ++e) {
    const int f = (e + 1) % 4;
    clip_by_edge(*poly, a.rx[e], a.ry[e], a.rx[f], a.ry[f], *scratch);
    Polygon* swap = poly;
    poly = scratch;
    scratch = swap;
  }
  const double inter = fmin(polygon_area(*poly), fmin(a.area, b.area));
  const double uni = a.area + b.area - inter;
  if (!(uni > 0) || !isfinite(uni)) return 0;
  return fmin(fmax(inter / uni, 0.0), 1.0);
}

__global__ void rotated_nms_mask_kernel(const float* __restrict__ boxes, std::int64_t n, std::int64_t stride,
                                        double iou_threshold, std::uint64_t* __restrict__ mask,
                                        std::int64_t col_blocks) {
  const std::int64_t row_block = blockIdx.y, col_block = blockIdx.x;
  const std::int64_t row = row_block * kNmsBlockSize + threadIdx.x;
  if (col_block < row_block) {  // every column box precedes every row box: nothing to suppress
    if (row < n) mask[row * col_blocks + col_block] = 0;
    return;
  }
  __shared__ Footprint columns[kNmsBlockSize];
  const std::int64_t col_start = col_block * kNmsBlockSize;
  const std::int64_t remaining = n - col_start;
  const int col_size = remaining < kNmsBlockSize ? static_cast<int>(remaining) : kNmsBlockSize;
  if (threadIdx.x < col_size) columns[threadIdx.x] = make_footprint(boxes + (col_start + threadIdx.x) * stride);
  __syncthreads();
  if (row >= n) return;
  const Footprint current = make_footprint(boxes + row * stride);
  std::uint64_t bits = 0;
  const int start = (row_block == col_block) ? static_cast<int>(threadIdx.x) + 1 : 0;
  for (int j = start; j < col_size; ++j)
    if (bev_iou(current, columns[j]) > iou_threshold) bits |= std::uint64_t(1) << j;
  mask[row * col_blocks + col_block] = bits;
}

}  // namespace

int launch_rotated_nms_mask(const float* boxes, std::int64_t n, std::int64_t stride, double iou_threshold,
                            std::uint64_t* mask, void* stream) {
  if (n == 0) return cudaSuccess;
  const std::int64_t col_blocks = (n + kNmsBlockSize - 1) / kNmsBlockSize;
  const dim3 blocks(static_cast<unsigned>(col_blocks), static_cast<unsigned>(col_blocks));
  rotated_nms_mask_kernel<<<blocks, kNmsBlockSize, 0, static_cast<cudaStream_t>(stream)>>>(
      boxes, n, stride, iou_threshold, mask, col_blocks);
  return static_cast<int>(cudaGetLastError());
}

}  // namespace toda::model::cuda
