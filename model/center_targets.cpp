#include "model/center_targets.h"

#include <ATen/ops/zeros.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <stdexcept>
#include <string>

namespace toda::model {

namespace {

std::string box_name(std::int64_t frame, std::int64_t box) {
  return "frame " + std::to_string(frame) + ", box " + std::to_string(box);
}

void validate_target_config(const TargetConfig& config) {
  if (config.out_size_factor <= 0)
    throw std::invalid_argument("center targets: out_size_factor must be positive, got " +
                                std::to_string(config.out_size_factor));
  if (!(config.gaussian_overlap > 0 && config.gaussian_overlap < 1))
    throw std::invalid_argument("center targets: gaussian_overlap must be in (0, 1), got " +
                                std::to_string(config.gaussian_overlap));
  if (config.min_radius < 0)
    throw std::invalid_argument("center targets: min_radius must be >= 0, got " +
                                std::to_string(config.min_radius));
  if (config.max_objects <= 0)
    throw std::invalid_argument("center targets: max_objects must be positive, got " +
                                std::to_string(config.max_objects));
}

void validate_grid(const HeadGrid& grid) {
  if (!(grid.cell_x > 0 && grid.cell_y > 0) || grid.width <= 0 || grid.height <= 0 ||
      !std::isfinite(grid.x_min) || !std::isfinite(grid.y_min))
    throw std::invalid_argument("center targets: the head grid needs positive cell sizes and extents, got " +
                                std::to_string(grid.width) + " x " + std::to_string(grid.height) +
                                " cells of " + std::to_string(grid.cell_x) + " x " +
                                std::to_string(grid.cell_y) + " m");
}

}  // namespace

HeadGrid make_head_grid(const PointCloudRange& range, const std::array<float, 2>& pillar_size,
                        int out_size_factor) {
  if (!(pillar_size[0] > 0 && pillar_size[1] > 0))
    throw std::invalid_argument("make_head_grid: pillar size must be positive, got " +
                                std::to_string(pillar_size[0]) + " x " + std::to_string(pillar_size[1]));
  if (out_size_factor <= 0)
    throw std::invalid_argument("make_head_grid: out_size_factor must be positive, got " +
                                std::to_string(out_size_factor));
  HeadGrid grid;
  grid.x_min = range[0];
  grid.y_min = range[1];
  grid.cell_x = double(pillar_size[0]) * out_size_factor;
  grid.cell_y = double(pillar_size[1]) * out_size_factor;
  const double nx = std::round((double(range[3]) - range[0]) / pillar_size[0]);
  const double ny = std::round((double(range[4]) - range[1]) / pillar_size[1]);
  if (!(nx >= out_size_factor && ny >= out_size_factor))
    throw std::invalid_argument("make_head_grid: the point-cloud range [" + std::to_string(range[0]) + ", " +
                                std::to_string(range[3]) + "] x [" + std::to_string(range[1]) + ", " +
                                std::to_string(range[4]) + "] holds less than one head cell");
  grid.width = std::int64_t(nx) / out_size_factor;
  grid.height = std::int64_t(ny) / out_size_factor;
  return grid;
}

float gaussian_radius(float height, float width, float min_overlap) {
  const float a1 = 1;
  const float b1 = height + width;
  const float c1 = width * height * (1 - min_overlap) / (1 + min_overlap);
  const float r1 = (b1 + std::sqrt(b1 * b1 - 4 * a1 * c1)) / 2;

  const float a2 = 4;
  const float b2 = 2 * (height + width);
  const float c2 = (1 - min_overlap) * width * height;
  const float r2 = (b2 + std::sqrt(b2 * b2 - 4 * a2 * c2)) / 2;

  const float a3 = 4 * min_overlap;
  const float b3 = -2 * min_overlap * (height + width);
  const float c3 = (min_overlap - 1) * width * height;
  const float r3 = (b3 + std::sqrt(b3 * b3 - 4 * a3 * c3)) / 2;
  return std::min(std::min(r1, r2), r3);
}

void draw_gaussian(const at::Tensor& heatmap, std::int64_t cx, std::int64_t cy, int radius) {
  if (radius < 0) throw std::invalid_argument("draw_gaussian: negative radius " + std::to_string(radius));
  if (heatmap.dim() != 2 || heatmap.scalar_type() != at::kFloat || !heatmap.device().is_cpu())
    throw std::invalid_argument("draw_gaussian: heatmap must be a float32 CPU [H, W] tensor");
  auto map = heatmap.accessor<float, 2>();
  const std::int64_t height = heatmap.size(0), width = heatmap.size(1);
  if (cx < 0 || cy < 0 || cx >= width || cy >= height)
    throw std::invalid_argument("draw_gaussian: centre cell (" + std::to_string(cx) + ", " +
                                std::to_string(cy) + ") is outside the " + std::to_string(width) + " x " +
                                std::to_string(height) + " heatmap");
  const double diameter = 2.0 * radius + 1;
  const double sigma = diameter / 6;
  const double denom = 2 * sigma * sigma;
  const std::int64_t left = std::min<std::int64_t>(cx, radius), right = std::min<std::int64_t>(width - cx, radius + 1);
  const std::int64_t top = std::min<std::int64_t>(cy, radius), bottom = std::min<std::int64_t>(height - cy, radius + 1);
  for (std::int64_t dy = -top; dy < bottom; ++dy) {
    for (std::int64_t dx = -left; dx < right; ++dx) {
      double g = std::exp(-double(dx * dx + dy * dy) / denom);
      if (g < DBL_EPSILON) g = 0;  // the peak is exp(0) = 1
      float& cell = map[cy + dy][cx + dx];
      cell = std::max(cell, float(g));
    }
  }
}

std::vector<TaskTargets> build_center_targets(const at::Tensor& gt_boxes,
                                              const std::vector<int>& classes_per_task,
                                              const HeadGrid& grid, const TargetConfig& config,
                                              bool with_velocity) {
  validate_target_config(config);
  validate_grid(grid);
  if (classes_per_task.empty())
    throw std::invalid_argument("center targets: at least one task is needed");
  for (std::size_t t = 0; t < classes_per_task.size(); ++t)
    if (classes_per_task[t] <= 0)
      throw std::invalid_argument("center targets: task " + std::to_string(t) + " has no classes");
  if (!gt_boxes.defined() || gt_boxes.dim() != 3 || (gt_boxes.size(2) != 8 && gt_boxes.size(2) != 10))
    throw std::invalid_argument(
        "center targets: gt_boxes must be [B, M, 8] or [B, M, 10], got " +
        (gt_boxes.defined() ? std::string(c10::str(gt_boxes.sizes())) : std::string("an undefined tensor")));
  if (!at::isFloatingType(gt_boxes.scalar_type()))
    throw std::invalid_argument("center targets: gt_boxes must be floating point, got " +
                                std::string(c10::toString(gt_boxes.scalar_type())));
  const std::int64_t columns = gt_boxes.size(2);
  if (with_velocity && columns != 10)
    throw std::invalid_argument(
        "center targets: a head with velocity needs gt_boxes [B, M, 10] (x, y, z, dx, dy, dz, heading, vx, vy, "
        "class), got " + std::to_string(columns) + " columns");

  const std::int64_t batch = gt_boxes.size(0), num_boxes = gt_boxes.size(1);
  const std::int64_t max_objects = config.max_objects;
  const std::int64_t code_size = with_velocity ? 10 : 8;
  const std::int64_t width = grid.width, height = grid.height;
  int total_classes = 0;
  std::vector<int> task_of_class, first_class_of_task;
  for (std::size_t t = 0; t < classes_per_task.size(); ++t) {
    first_class_of_task.push_back(total_classes);
    for (int c = 0; c < classes_per_task[t]; ++c) task_of_class.push_back(int(t));
    total_classes += classes_per_task[t];
  }

  std::vector<TaskTargets> targets(classes_per_task.size());
  for (std::size_t t = 0; t < targets.size(); ++t) {
    const auto f32 = at::TensorOptions().dtype(at::kFloat);
    targets[t].heatmap = at::zeros({batch, classes_per_task[t], height, width}, f32);
    targets[t].indices = at::zeros({batch, max_objects}, f32.dtype(at::kLong));
    targets[t].mask = at::zeros({batch, max_objects}, f32.dtype(at::kBool));
    targets[t].box_targets = at::zeros({batch, max_objects, code_size}, f32);
  }

  const at::Tensor boxes = gt_boxes.detach().to(at::kCPU, at::kFloat).contiguous();
  const float* data = boxes.data_ptr<float>();
  const float overlap = float(config.gaussian_overlap);
  const float cell_x = float(grid.cell_x), cell_y = float(grid.cell_y);
  const float x_min = float(grid.x_min), y_min = float(grid.y_min);
  std::vector<std::int64_t> used(targets.size());
  for (std::int64_t b = 0; b < batch; ++b) {
    std::fill(used.begin(), used.end(), 0);
    for (std::int64_t m = 0; m < num_boxes; ++m) {
      const float* box = data + (b * num_boxes + m) * columns;
      const float cls = box[columns - 1];
      if (cls == 0) continue;  // padding
      if (!(cls >= 1 && cls <= float(total_classes)) || cls != std::floor(cls))
        throw std::invalid_argument("center targets: " + box_name(b, m) + " has class " + std::to_string(cls) +
                                    ", not an integer in [0, " + std::to_string(total_classes) + "]");
      for (std::int64_t c = 0; c + 1 < columns; ++c)
        if (!std::isfinite(box[c]))
          throw std::invalid_argument("center targets: " + box_name(b, m) + " has a non-finite value in column " +
                                      std::to_string(c));
      const int global_class = int(cls) - 1;
      const int t = task_of_class[std::size_t(global_class)];
      TaskTargets& task = targets[std::size_t(t)];
      std::int64_t& slot = used[std::size_t(t)];
      if (slot >= max_objects) continue;

      const float dx_cells = box[3] / cell_x, dy_cells = box[4] / cell_y;
      if (!(dx_cells > 0 && dy_cells > 0 && box[5] > 0)) continue;
      const float cx = (box[0] - x_min) / cell_x, cy = (box[1] - y_min) / cell_y;
      if (!(cx >= 0 && cy >= 0)) continue;
      const auto ix = std::int64_t(cx), iy = std::int64_t(cy);
      if (ix >= width || iy >= height) continue;

      const int radius = std::max(int(gaussian_radius(dx_cells, dy_cells, overlap)), config.min_radius);
      const at::Tensor class_map = task.heatmap[b][global_class - first_class_of_task[std::size_t(t)]];
      draw_gaussian(class_map, ix, iy, radius);

      task.indices.data_ptr<std::int64_t>()[b * max_objects + slot] = iy * width + ix;
      task.mask.data_ptr<bool>()[b * max_objects + slot] = true;
      float* target = task.box_targets.data_ptr<float>() + (b * max_objects + slot) * code_size;
      target[0] = cx - float(ix);
      target[1] = cy - float(iy);
      target[2] = box[2];
      target[3] = std::log(box[3]);
      target[4] = std::log(box[4]);
      target[5] = std::log(box[5]);
      target[6] = std::cos(box[6]);
      target[7] = std::sin(box[6]);
      if (with_velocity) {
        target[8] = box[7];
        target[9] = box[8];
      }
      ++slot;
    }
  }

  if (!gt_boxes.device().is_cpu()) {
    for (TaskTargets& task : targets) {
      task.heatmap = task.heatmap.to(gt_boxes.device());
      task.indices = task.indices.to(gt_boxes.device());
      task.mask = task.mask.to(gt_boxes.device());
      task.box_targets = task.box_targets.to(gt_boxes.device());
    }
  }
  return targets;
}

}  // namespace toda::model
