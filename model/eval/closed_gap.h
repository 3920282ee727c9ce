// The closed-gap metric of domain adaptation: how much of the distance from a
// source-only model to the fully supervised target model (the oracle) a
// method recovers.
#pragma once

namespace toda::eval {

// (model - source_only) / (oracle - source_only). Throws std::invalid_argument
// when the oracle does not beat source-only (the gap is zero or negative) or
// any input is not finite.
double closed_gap(double model, double source_only, double oracle);

}  // namespace toda::eval
