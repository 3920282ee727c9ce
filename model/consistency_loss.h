// The consistency loss of TODA's AdvMix stage (the paper's L_cons): the
// student's boxes on the adversarially mixed view (AM) and on the clean mixed
// view (PM) of the same scans should agree.
//
// Per sample i, every AM box is matched to its nearest PM box by squared 3D
// centre distance, and every PM box to its nearest AM box (both directions).
// A match counts when its squared centre distance is under
// match_gate_m2 (1 m^2, as the reference; +inf gives the paper's ungated
// form). The per-sample loss is the sum of the matched pairs' terms divided
// by N_AM + N_PM (all boxes of the sample, matched or not); L_cons is the mean
// over the samples that have at least one box in either view (others add 0
// and are not counted, so an empty batch gives 0 without NaN).
//
// Pair term, over box = (x, y, z, dx, dy, dz):
//   kPaperL2:           || b_a - b_b ||_2 over the six values (the paper);
//   kReferenceL1Sq:     sum |centre diff| + sum (size diff)^2 (the code).
// The loss is differentiable in both box sets -- the gradient reaches the
// student through both views (the reference detaches both, so its term never
// trains anything). Matching itself (the argmin) is not differentiated.
#pragma once

#include <ATen/core/Tensor.h>

#include <limits>
#include <vector>

namespace toda::model {

enum class ConsistencyTerm { kPaperL2, kReferenceL1Sq };

struct ConsistencyLossOptions {
  ConsistencyTerm term = ConsistencyTerm::kPaperL2;
  double match_gate_m2 = 1.0;
};

// am[i], pm[i]: float [N, >= 6] boxes (x, y, z, dx, dy, dz, ...) of sample i
// in one common frame (the views' shared global augmentation inverted). The
// two lists must have the same length. Returns a scalar tensor.
at::Tensor consistency_loss(const std::vector<at::Tensor>& am, const std::vector<at::Tensor>& pm,
                            const ConsistencyLossOptions& options = {});

}  // namespace toda::model
