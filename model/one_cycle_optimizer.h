// adam_onecycle, as OpenPCDet trains CenterPoint: Adam with decoupled weight
// decay, whose learning rate and beta1 follow a cosine one-cycle schedule;
// plus the gradient-norm clip that goes with it.
//
// Guarantees:
//  - Schedule (OpenPCDet's OneCycle): with s = floor(pct_start * T) over
//    T total steps, step k < s anneals the LR by cosine from lr / div_factor
//    up to lr and beta1 from moms[0] down to moms[1]; steps s <= k < T anneal
//    the LR from lr down to lr / div_factor / final_div_factor and beta1
//    back up to moms[0]. Steps at or past T keep the final values.
//  - A step at position k: every parameter with a gradient is first scaled
//    by (1 - lr_k * weight_decay) (decoupled decay, on all parameters as
//    OpenPCDet's true_wd with bn_wd), then takes torch.optim.Adam's update
//    with beta1 = beta1_k, beta2 = 0.99 (OpenPCDet's adam_onecycle), eps 1e-8
//    and bias corrections from the parameter's own step count. Parameters
//    without a gradient are left alone and their step count does not move.
//  - The whole state (per parameter exp_avg, exp_avg_sq, step; the schedule
//    position) can be read and restored, so that training resumes bit-exactly
//    (model/checkpoint.h).
//  - The update is made of ATen foreach ops: one fused launch per op on the
//    GPU, no host synchronisation.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <vector>

#include "model/detector_config.h"

namespace torch::nn {
class Module;
}

namespace toda::model {

// OpenPCDet's adam_onecycle builds Adam with betas (0.9, 0.99); the
// one-cycle schedule then drives beta1.
constexpr double kOneCycleAdamBeta2 = 0.99;
constexpr double kOneCycleAdamEps = 1e-8;

// Throws std::invalid_argument naming the field when a value is out of range.
void validate_optimizer_config(const OptimizerConfig& config);

class OneCycleSchedule {
 public:
  // total_steps > 0 (epochs x iterations per epoch).
  OneCycleSchedule(const OptimizerConfig& config, std::int64_t total_steps);

  double learning_rate(std::int64_t step) const;
  double beta1(std::int64_t step) const;
  std::int64_t total_steps() const { return total_steps_; }
  std::int64_t peak_step() const { return peak_step_; }  // floor(pct_start * total_steps)

 private:
  double interpolate(std::int64_t step, double up_start, double up_end, double down_end) const;

  OptimizerConfig config_;
  std::int64_t total_steps_;
  std::int64_t peak_step_;
};

struct NamedParameter {
  std::string name;
  at::Tensor tensor;  // a leaf that requires grad
};

struct AdamParamState {
  at::Tensor exp_avg;     // first moment, like the parameter
  at::Tensor exp_avg_sq;  // second moment, like the parameter
  std::int64_t step = 0;  // updates this parameter has received
};

class OneCycleOptimizer {
 public:
  // Parameter names must be unique and the tensors defined, floating point
  // leaves; throws std::invalid_argument otherwise.
  OneCycleOptimizer(std::vector<NamedParameter> parameters, const OptimizerConfig& config,
                    std::int64_t total_steps);
  // The module's named_parameters(), in their order.
  OneCycleOptimizer(const torch::nn::Module& module, const OptimizerConfig& config, std::int64_t total_steps);

  // One update at the current schedule position, which then advances by one.
  void step();
  // Drops every gradient (set_to_none, as PyTorch's default).
  void zero_grad();

  double current_learning_rate() const { return schedule_.learning_rate(schedule_step_); }
  double current_beta1() const { return schedule_.beta1(schedule_step_); }
  std::int64_t schedule_step() const { return schedule_step_; }
  const OneCycleSchedule& schedule() const { return schedule_; }
  const OptimizerConfig& config() const { return config_; }
  const std::vector<NamedParameter>& parameters() const { return parameters_; }
  const std::vector<AdamParamState>& states() const { return states_; }

  // Replaces the state: one entry per parameter, in parameters() order, with
  // tensors of the parameter's shape and dtype (copied onto its device), and
  // the schedule position. Throws std::invalid_argument on any mismatch and
  // then leaves the optimizer unchanged.
  void restore(std::int64_t schedule_step, const std::vector<AdamParamState>& states);

 private:
  OptimizerConfig config_;
  OneCycleSchedule schedule_;
  std::vector<NamedParameter> parameters_;
  std::vector<AdamParamState> states_;
  std::int64_t schedule_step_ = 0;
};

// torch.nn.utils.clip_grad_norm_: the L2 norm of all the gradients taken
// together; when it exceeds max_norm, every gradient is scaled by
// max_norm / (norm + 1e-6). Parameters without a gradient are ignored.
// Returns the norm before clipping as a 0-dim tensor of the first
// gradient's dtype and device (float 0 when there is none). No host
// synchronisation.
at::Tensor clip_grad_norm(const std::vector<NamedParameter>& parameters, double max_norm);

}  // namespace toda::model
