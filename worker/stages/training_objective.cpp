#include "worker/stages/training_objective.h"

#include <stdexcept>

namespace toda::stages {

double LossReport::part(const std::string& name) const {
  for (const LossPart& p : parts)
    if (p.name == name) return p.value;
  throw std::out_of_range("loss report: no part named '" + name + "'");
}

}  // namespace toda::stages
