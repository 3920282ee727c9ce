#include "model/one_cycle_optimizer.h"

#include <ATen/TensorOperators.h>
#include <ATen/ops/_foreach_add.h>
#include <ATen/ops/_foreach_addcdiv.h>
#include <ATen/ops/_foreach_addcmul.h>
#include <ATen/ops/_foreach_div.h>
#include <ATen/ops/_foreach_lerp.h>
#include <ATen/ops/_foreach_mul.h>
#include <ATen/ops/_foreach_norm.h>
#include <ATen/ops/_foreach_sqrt.h>
#include <ATen/ops/linalg_vector_norm.h>
#include <ATen/ops/stack.h>
#include <ATen/ops/zeros.h>
#include <ATen/ops/zeros_like.h>
#include <c10/core/GradMode.h>
#include <torch/nn/module.h>

#include <cmath>
#include <set>
#include <stdexcept>
#include <string>

namespace toda::model {

namespace {

constexpr double kPi = 3.14159265358979323846;

// OpenPCDet's annealing_cos: from `start` at pct 0 to `end` at pct 1.
double annealing_cos(double start, double end, double pct) {
  return end + (start - end) / 2 * (std::cos(kPi * pct) + 1);
}

void require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

std::vector<NamedParameter> named_parameters_of(const torch::nn::Module& module) {
  std::vector<NamedParameter> out;
  for (const auto& item : module.named_parameters(/*recurse=*/true)) out.push_back({item.key(), item.value()});
  return out;
}

}  // namespace

void validate_optimizer_config(const OptimizerConfig& c) {
  require(std::isfinite(c.lr) && c.lr > 0, "optimizer: lr must be positive, got " + std::to_string(c.lr));
  require(std::isfinite(c.weight_decay) && c.weight_decay >= 0,
          "optimizer: weight_decay must be >= 0, got " + std::to_string(c.weight_decay));
  for (double m : c.moms)
    require(m >= 0 && m < 1, "optimizer: moms must lie in [0, 1), got " + std::to_string(m));
  require(c.pct_start > 0 && c.pct_start < 1,
          "optimizer: pct_start must lie in (0, 1), got " + std::to_string(c.pct_start));
  require(std::isfinite(c.div_factor) && c.div_factor > 0,
          "optimizer: div_factor must be positive, got " + std::to_string(c.div_factor));
  require(std::isfinite(c.final_div_factor) && c.final_div_factor > 0,
          "optimizer: final_div_factor must be positive, got " + std::to_string(c.final_div_factor));
  require(std::isfinite(c.grad_norm_clip) && c.grad_norm_clip > 0,
          "optimizer: grad_norm_clip must be positive, got " + std::to_string(c.grad_norm_clip));
}

OneCycleSchedule::OneCycleSchedule(const OptimizerConfig& config, std::int64_t total_steps)
    : config_(config), total_steps_(total_steps) {
  validate_optimizer_config(config);
  require(total_steps > 0, "optimizer: total_steps must be positive, got " + std::to_string(total_steps));
  peak_step_ = std::int64_t(std::floor(config.pct_start * double(total_steps)));
}

double OneCycleSchedule::interpolate(std::int64_t step, double up_start, double up_end, double down_end) const {
  if (step < 0) step = 0;
  if (step < peak_step_) return annealing_cos(up_start, up_end, double(step) / double(peak_step_));
  const double pct = std::min(1.0, double(step - peak_step_) / double(total_steps_ - peak_step_));
  return annealing_cos(up_end, down_end, pct);
}

double OneCycleSchedule::learning_rate(std::int64_t step) const {
  const double low = config_.lr / config_.div_factor;
  return interpolate(step, low, config_.lr, low / config_.final_div_factor);
}

double OneCycleSchedule::beta1(std::int64_t step) const {
  return interpolate(step, config_.moms[0], config_.moms[1], config_.moms[0]);
}

OneCycleOptimizer::OneCycleOptimizer(std::vector<NamedParameter> parameters, const OptimizerConfig& config,
                                     std::int64_t total_steps)
    : config_(config), schedule_(config, total_steps), parameters_(std::move(parameters)) {
  require(!parameters_.empty(), "optimizer: no parameters to optimise");
  std::set<std::string> names;
  for (const NamedParameter& p : parameters_) {
    require(p.tensor.defined(), "optimizer: parameter '" + p.name + "' is undefined");
    require(at::isFloatingType(p.tensor.scalar_type()),
            "optimizer: parameter '" + p.name + "' is not floating point");
    require(p.tensor.is_leaf(), "optimizer: parameter '" + p.name + "' is not a leaf tensor");
    require(names.insert(p.name).second, "optimizer: parameter name '" + p.name + "' appears twice");
  }
  states_.reserve(parameters_.size());
  for (const NamedParameter& p : parameters_) {
    AdamParamState s;
    s.exp_avg = at::zeros_like(p.tensor, at::MemoryFormat::Preserve).detach();
    s.exp_avg_sq = at::zeros_like(p.tensor, at::MemoryFormat::Preserve).detach();
    states_.push_back(std::move(s));
  }
}

OneCycleOptimizer::OneCycleOptimizer(const torch::nn::Module& module, const OptimizerConfig& config,
                                     std::int64_t total_steps)
    : OneCycleOptimizer(named_parameters_of(module), config, total_steps) {}

void OneCycleOptimizer::step() {
  const c10::NoGradGuard no_grad;
  const double lr = current_learning_rate();
  const double beta1 = current_beta1();
  const double beta2 = kOneCycleAdamBeta2;
  std::vector<at::Tensor> params, grads, exp_avgs, exp_avg_sqs;
  std::vector<at::Scalar> step_sizes, bias_correction2_sqrt;
  for (std::size_t i = 0; i < parameters_.size(); ++i) {
    const at::Tensor& grad = parameters_[i].tensor.grad();
    if (!grad.defined()) continue;
    AdamParamState& s = states_[i];
    ++s.step;
    params.push_back(parameters_[i].tensor);
    grads.push_back(grad);
    exp_avgs.push_back(s.exp_avg);
    exp_avg_sqs.push_back(s.exp_avg_sq);
    const double bias_correction1 = 1 - std::pow(beta1, double(s.step));
    const double bias_correction2 = 1 - std::pow(beta2, double(s.step));
    step_sizes.emplace_back(-lr / bias_correction1);
    bias_correction2_sqrt.emplace_back(std::sqrt(bias_correction2));
  }
  if (!params.empty()) {
    if (config_.weight_decay != 0) at::_foreach_mul_(params, 1 - lr * config_.weight_decay);
    at::_foreach_lerp_(exp_avgs, grads, 1 - beta1);
    at::_foreach_mul_(exp_avg_sqs, beta2);
    at::_foreach_addcmul_(exp_avg_sqs, grads, grads, 1 - beta2);
    std::vector<at::Tensor> denom = at::_foreach_sqrt(exp_avg_sqs);
    at::_foreach_div_(denom, bias_correction2_sqrt);
    at::_foreach_add_(denom, kOneCycleAdamEps);
    at::_foreach_addcdiv_(params, exp_avgs, denom, step_sizes);
  }
  ++schedule_step_;
}

void OneCycleOptimizer::zero_grad() {
  for (NamedParameter& p : parameters_)
    if (p.tensor.grad().defined()) p.tensor.mutable_grad().reset();
}

void OneCycleOptimizer::restore(std::int64_t schedule_step, const std::vector<AdamParamState>& states) {
  require(schedule_step >= 0, "optimizer restore: negative schedule step " + std::to_string(schedule_step));
  require(states.size() == parameters_.size(), "optimizer restore: " + std::to_string(states.size()) +
                                                   " parameter states for " + std::to_string(parameters_.size()) +
                                                   " parameters");
  for (std::size_t i = 0; i < states.size(); ++i) {
    const at::Tensor& p = parameters_[i].tensor;
    const std::string where = "optimizer restore: parameter '" + parameters_[i].name + "': ";
    require(states[i].step >= 0, where + "negative step count");
    for (const at::Tensor* t : {&states[i].exp_avg, &states[i].exp_avg_sq}) {
      require(t->defined(), where + "missing moment tensor");
      require(t->sizes() == p.sizes(), where + "moment of shape " + std::string(c10::str(t->sizes())) +
                                           " for a parameter of shape " + std::string(c10::str(p.sizes())));
      require(t->scalar_type() == p.scalar_type(),
              where + "moment of dtype " + std::string(c10::toString(t->scalar_type())) + " for a " +
                  std::string(c10::toString(p.scalar_type())) + " parameter");
    }
  }
  const c10::NoGradGuard no_grad;
  for (std::size_t i = 0; i < states.size(); ++i) {
    states_[i].exp_avg.copy_(states[i].exp_avg);
    states_[i].exp_avg_sq.copy_(states[i].exp_avg_sq);
    states_[i].step = states[i].step;
  }
  schedule_step_ = schedule_step;
}

at::Tensor clip_grad_norm(const std::vector<NamedParameter>& parameters, double max_norm) {
  require(std::isfinite(max_norm) && max_norm > 0, "clip_grad_norm: max_norm must be positive, got " +
                                                        std::to_string(max_norm));
  std::vector<at::Tensor> grads;
  for (const NamedParameter& p : parameters)
    if (p.tensor.grad().defined()) grads.push_back(p.tensor.grad());
  if (grads.empty()) return at::zeros({}, at::TensorOptions().dtype(at::kFloat));
  const c10::NoGradGuard no_grad;
  std::vector<at::Tensor> norms = at::_foreach_norm(grads, 2);
  for (at::Tensor& n : norms) n = n.to(grads[0].options());
  const at::Tensor total = at::linalg_vector_norm(at::stack(norms), 2);
  const at::Tensor coefficient = (max_norm / (total + 1e-6)).clamp_max(1.0);
  at::_foreach_mul_(grads, coefficient);
  return total;
}

}  // namespace toda::model
