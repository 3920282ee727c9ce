#include "model/consistency_loss.h"

#include <ATen/ops/abs.h>
#include <ATen/ops/cdist.h>
#include <ATen/ops/sqrt.h>
#include <ATen/ops/zeros.h>
#include <c10/util/Exception.h>

#include <stdexcept>
#include <string>

namespace toda::model {
namespace {

// Sum of the terms of every box in `from` that matches a box in `to` within
// the gate. from: [Nf, 6], to: [Nt, 6]; Nt > 0.
at::Tensor directed_sum(const at::Tensor& from, const at::Tensor& to, const ConsistencyLossOptions& options) {
  const at::Tensor centres_from = from.slice(1, 0, 3);
  const at::Tensor centres_to = to.slice(1, 0, 3);
  // Squared centre distances [Nf, Nt], computed on detached values: the
  // choice of partner is not differentiated, the pair term is.
  const at::Tensor diff = centres_from.detach().unsqueeze(1) - centres_to.detach().unsqueeze(0);
  const at::Tensor d2 = (diff * diff).sum(-1);
  auto [best_d2, best] = d2.min(1);
  const at::Tensor valid = best_d2 < options.match_gate_m2;
  const at::Tensor partner = to.index_select(0, best);
  const at::Tensor delta = from - partner;
  at::Tensor term;
  if (options.term == ConsistencyTerm::kPaperL2) {
    // sqrt is not differentiable at 0: a tiny floor keeps identical boxes at
    // a zero gradient instead of NaN.
    term = at::sqrt((delta * delta).sum(-1) + 1e-12);
  } else {
    term = at::abs(delta.slice(1, 0, 3)).sum(-1) + (delta.slice(1, 3, 6) * delta.slice(1, 3, 6)).sum(-1);
  }
  return (term * valid.to(term.scalar_type())).sum();
}

at::Tensor checked_boxes(const at::Tensor& boxes, const char* view, std::size_t sample) {
  TORCH_CHECK(boxes.defined() && boxes.dim() == 2 && boxes.size(1) >= 6, "consistency_loss: ", view, " boxes of sample ",
              sample, " must be [N, >= 6], got ", boxes.defined() ? boxes.sizes() : at::IntArrayRef{});
  TORCH_CHECK(at::isFloatingType(boxes.scalar_type()), "consistency_loss: ", view, " boxes must be floating point");
  return boxes.slice(1, 0, 6);
}

}  // namespace

at::Tensor consistency_loss(const std::vector<at::Tensor>& am, const std::vector<at::Tensor>& pm,
                            const ConsistencyLossOptions& options) {
  TORCH_CHECK(am.size() == pm.size(), "consistency_loss: ", am.size(), " AM samples but ", pm.size(), " PM samples");
  TORCH_CHECK(options.match_gate_m2 > 0, "consistency_loss: match_gate_m2 must be > 0");
  at::Tensor total;
  int counted = 0;
  for (std::size_t i = 0; i < am.size(); ++i) {
    const at::Tensor a = checked_boxes(am[i], "AM", i);
    const at::Tensor p = checked_boxes(pm[i], "PM", i);
    const auto n = a.size(0) + p.size(0);
    if (n == 0) continue;
    at::Tensor sum = at::zeros({}, a.options());
    if (a.size(0) > 0 && p.size(0) > 0) sum = directed_sum(a, p, options) + directed_sum(p, a, options);
    // A sample with boxes in one view only has no pairs: it contributes 0 but
    // still counts in the mean (its boxes still count in N_AM + N_PM), and the
    // zero is tied to both inputs so the graph stays connected.
    else sum = sum + 0 * (a.sum() + p.sum());
    const at::Tensor sample_loss = sum / static_cast<double>(n);
    total = total.defined() ? total + sample_loss : sample_loss;
    ++counted;
  }
  if (!total.defined()) {
    const auto& ref = !am.empty() ? am.front() : at::Tensor();
    return ref.defined() ? at::zeros({}, ref.options()) : at::zeros({});
  }
  return total / static_cast<double>(counted);
}

}  // namespace toda::model
