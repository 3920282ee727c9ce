#include "model/eval/closed_gap.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace toda::eval {

double closed_gap(double model, double source_only, double oracle) {
  if (!std::isfinite(model) || !std::isfinite(source_only) || !std::isfinite(oracle)) {
    throw std::invalid_argument("closed_gap: metrics must be finite");
  }
  const double gap = oracle - source_only;
  if (!(gap > 0)) {
    throw std::invalid_argument("closed_gap: the oracle (" + std::to_string(oracle) +
                                ") must beat source-only (" + std::to_string(source_only) + ")");
  }
  return (model - source_only) / gap;
}

}  // namespace toda::eval
