#include "model/rotated_nms.h"

#include <ATen/ops/empty.h>
#include <ATen/ops/isfinite.h>
#include <ATen/ops/sort.h>
#include <ATen/ops/tensor.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "augment/data/geometry.h"

#ifdef TODA_WITH_CUDA
#include <c10/cuda/CUDAGuard.h>
#include <c10/cuda/CUDAStream.h>
#include <cuda_runtime_api.h>

#include "model/rotated_nms_kernel.h"
#endif

namespace toda::model {

namespace {

std::string shape_of(const at::Tensor& t) {
  return t.defined() ? std::string(c10::str(t.sizes())) : std::string("undefined");
}

void check_boxes(const at::Tensor& boxes, const char* what) {
  if (!boxes.defined() || boxes.dim() != 2 || boxes.size(1) < 7)
    throw std::invalid_argument(std::string(what) + " must be [N, >=7] (x, y, z, dx, dy, dz, heading), got " +
                                shape_of(boxes));
  if (!at::isFloatingType(boxes.scalar_type()))
    throw std::invalid_argument(std::string(what) + " must be floating point, got " +
                                std::string(c10::toString(boxes.scalar_type())));
  if (boxes.size(0) > 0 && !at::isfinite(boxes.slice(1, 0, 7)).all().item<bool>())
    throw std::invalid_argument(std::string(what) + " hold a non-finite value");
}

// Rows of a CPU [N, >=7] tensor as Box3D, in double.
std::vector<toda::data::Box3D> to_box3d(const at::Tensor& rows) {
  const at::Tensor cpu = rows.slice(1, 0, 7).to(at::kCPU, at::kDouble).contiguous();
  const double* p = cpu.data_ptr<double>();
  std::vector<toda::data::Box3D> boxes(std::size_t(cpu.size(0)));
  for (auto& box : boxes) {
    box.center = Eigen::Vector3d(p[0], p[1], p[2]);
    box.size = Eigen::Vector3d(p[3], p[4], p[5]);
    box.heading = p[6];
    p += 7;
  }
  return boxes;
}

// The greedy pass over boxes already in visiting order; positions kept.
std::vector<std::int64_t> greedy_nms_cpu(const std::vector<toda::data::Box3D>& boxes, double threshold,
                                         std::int64_t max_keep) {
  const std::size_t n = boxes.size();
  std::vector<double> reach(n);  // half-diagonal: footprints farther apart than the sum cannot overlap
  for (std::size_t i = 0; i < n; ++i) reach[i] = std::hypot(boxes[i].size.x() / 2, boxes[i].size.y() / 2);
  std::vector<bool> suppressed(n, false);
  std::vector<std::int64_t> keep;
  for (std::size_t i = 0; i < n; ++i) {
    if (suppressed[i]) continue;
    keep.push_back(std::int64_t(i));
    if (max_keep >= 0 && std::int64_t(keep.size()) >= max_keep) break;
    for (std::size_t j = i + 1; j < n; ++j) {
      if (suppressed[j]) continue;
      const double ox = boxes[j].center.x() - boxes[i].center.x();
      const double oy = boxes[j].center.y() - boxes[i].center.y();
      const double r = reach[i] + reach[j];
      if (ox * ox + oy * oy > r * r) continue;  // IoU 0, never above a threshold >= 0
      if (toda::data::bev_iou(boxes[i], boxes[j]) > threshold) suppressed[j] = true;
    }
  }
  return keep;
}

#ifdef TODA_WITH_CUDA
std::vector<std::int64_t> greedy_nms_cuda(const at::Tensor& sorted_boxes, double threshold, std::int64_t max_keep) {
  const c10::cuda::CUDAGuard guard(sorted_boxes.device());
  const at::Tensor rows = sorted_boxes.to(at::kFloat).contiguous();
  const std::int64_t n = rows.size(0);
  const std::int64_t col_blocks = (n + cuda::kNmsBlockSize - 1) / cuda::kNmsBlockSize;
  const at::Tensor mask = at::empty({n, col_blocks}, rows.options().dtype(at::kLong));
  const int err = cuda::launch_rotated_nms_mask(rows.data_ptr<float>(), n, rows.size(1), threshold,
                                                reinterpret_cast<std::uint64_t*>(mask.data_ptr<std::int64_t>()),
                                                c10::cuda::getCurrentCUDAStream().stream());
  if (err != 0)
    throw std::runtime_error(std::string("rotated_nms: CUDA launch failed: ") +
                             cudaGetErrorString(static_cast<cudaError_t>(err)));
  const at::Tensor host = mask.cpu();
  const auto* bits = reinterpret_cast<const std::uint64_t*>(host.data_ptr<std::int64_t>());
  std::vector<std::uint64_t> removed(std::size_t(col_blocks), 0);
  std::vector<std::int64_t> keep;
  for (std::int64_t i = 0; i < n; ++i) {
    const std::int64_t block = i / cuda::kNmsBlockSize, bit = i % cuda::kNmsBlockSize;
    if (removed[std::size_t(block)] & (std::uint64_t(1) << bit)) continue;
    keep.push_back(i);
    if (max_keep >= 0 && std::int64_t(keep.size()) >= max_keep) break;
    const std::uint64_t* row = bits + i * col_blocks;
    for (std::int64_t w = block; w < col_blocks; ++w) removed[std::size_t(w)] |= row[w];
  }
  return keep;
}
#endif

}  // namespace

at::Tensor rotated_nms(const at::Tensor& boxes, const at::Tensor& scores, double iou_threshold,
                       std::int64_t max_keep) {
  check_boxes(boxes, "rotated_nms: boxes");
  if (!scores.defined() || scores.dim() != 1 || scores.size(0) != boxes.size(0))
    throw std::invalid_argument("rotated_nms: scores must be [N] with N = " + std::to_string(boxes.size(0)) +
                                ", got " + shape_of(scores));
  if (scores.device() != boxes.device())
    throw std::invalid_argument("rotated_nms: boxes on " + boxes.device().str() + " but scores on " +
                                scores.device().str());
  if (!(iou_threshold >= 0 && iou_threshold <= 1))
    throw std::invalid_argument("rotated_nms: iou_threshold must be in [0, 1], got " + std::to_string(iou_threshold));
  if (scores.size(0) > 0 && !at::isfinite(scores).all().item<bool>())
    throw std::invalid_argument("rotated_nms: scores hold a non-finite value");
  const auto long_options = boxes.options().dtype(at::kLong);
  if (boxes.size(0) == 0 || max_keep == 0) return at::empty({0}, long_options);

  const at::Tensor order = std::get<1>(at::sort(scores, /*stable=*/true, /*dim=*/0, /*descending=*/true));
  const at::Tensor sorted = boxes.index_select(0, order);
  std::vector<std::int64_t> keep;
  if (boxes.is_cuda()) {
#ifdef TODA_WITH_CUDA
    keep = greedy_nms_cuda(sorted, iou_threshold, max_keep);
#else
    throw std::invalid_argument("rotated_nms: toda was built without CUDA");
#endif
  } else {
    keep = greedy_nms_cpu(to_box3d(sorted), iou_threshold, max_keep);
  }
  const at::Tensor positions = at::tensor(at::ArrayRef<std::int64_t>(keep), at::TensorOptions().dtype(at::kLong));
  return order.index_select(0, positions.to(order.device()));
}

at::Tensor rotated_bev_iou(const at::Tensor& a, const at::Tensor& b) {
  check_boxes(a, "rotated_bev_iou: a");
  check_boxes(b, "rotated_bev_iou: b");
  const Eigen::MatrixXd m = toda::data::bev_iou_matrix(to_box3d(a), to_box3d(b));
  at::Tensor out = at::empty({a.size(0), b.size(0)}, at::TensorOptions().dtype(at::kDouble));
  auto acc = out.accessor<double, 2>();
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) acc[i][j] = m(i, j);
  return out;
}

}  // namespace toda::model
