#include "model/eval/numpy_interp.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace toda::eval {

std::vector<double> numpy_interp(const std::vector<double>& x, const std::vector<double>& xp,
                                 const std::vector<double>& fp, double left, double right) {
  if (xp.size() != fp.size()) throw std::invalid_argument("numpy_interp: xp and fp differ in length");
  if (xp.empty()) throw std::invalid_argument("numpy_interp: xp is empty");
  const std::size_t n = xp.size();
  std::vector<double> out(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double v = x[i];
    if (std::isnan(v)) {
      out[i] = v;
      continue;
    }
    if (v < xp[0]) {
      out[i] = left;
      continue;
    }
    if (v > xp[n - 1]) {
      out[i] = right;
      continue;
    }
    // The last j with xp[j] <= v (numpy's binary search lands there for a
    // non-decreasing xp, whatever its guess).
    const std::size_t j = static_cast<std::size_t>(std::upper_bound(xp.begin(), xp.end(), v) - xp.begin()) - 1;
    if (j == n - 1 || xp[j] == v) {
      out[i] = fp[j];
      continue;
    }
    const double slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
    double r = slope * (v - xp[j]) + fp[j];
    if (std::isnan(r)) {
      r = slope * (v - xp[j + 1]) + fp[j + 1];
      if (std::isnan(r) && fp[j] == fp[j + 1]) r = fp[j];
    }
    out[i] = r;
  }
  return out;
}

std::vector<double> numpy_interp(const std::vector<double>& x, const std::vector<double>& xp,
                                 const std::vector<double>& fp) {
  if (fp.empty()) throw std::invalid_argument("numpy_interp: fp is empty");
  return numpy_interp(x, xp, fp, fp.front(), fp.back());
}

}  // namespace toda::eval
