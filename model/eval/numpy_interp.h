// Piecewise-linear interpolation with exactly numpy.interp's semantics, so
// that metrics defined by Python reference code (the nuScenes devkit) can be
// reproduced to the last bit of their interpolation step.
//
// Guarantees, for xp non-decreasing (repeated values allowed, as in a
// recall curve with false positives):
//  - x < xp[0] gives `left`, x > xp.back() gives `right`;
//  - otherwise j is the last index with xp[j] <= x; x == xp[j] (or j the
//    last index) gives fp[j], else fp[j] + slope * (x - xp[j]) with
//    slope = (fp[j+1] - fp[j]) / (xp[j+1] - xp[j]), retried from the right
//    end when that is NaN, as numpy does;
//  - a single-point xp gives left / fp[0] / right; a NaN x gives NaN.
// xp and fp must have the same, non-zero length (std::invalid_argument).
#pragma once

#include <vector>

namespace toda::eval {

// numpy.interp(x, xp, fp, left, right).
std::vector<double> numpy_interp(const std::vector<double>& x, const std::vector<double>& xp,
                                 const std::vector<double>& fp, double left, double right);

// numpy.interp(x, xp, fp) with numpy's defaults left = fp[0], right = fp.back().
std::vector<double> numpy_interp(const std::vector<double>& x, const std::vector<double>& xp,
                                 const std::vector<double>& fp);

}  // namespace toda::eval
