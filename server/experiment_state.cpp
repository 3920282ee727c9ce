#include "server/experiment_state.h"

#include <algorithm>
#include <cctype>
#include <stdexcept>

namespace toda::server {

namespace {

std::string lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

int canonical_index(v1::Stage stage) {
  const auto& all = canonical_stages();
  const auto it = std::find(all.begin(), all.end(), stage);
  return it == all.end() ? -1 : static_cast<int>(it - all.begin());
}

}  // namespace

const char* trigger_name(Trigger trigger) {
  switch (trigger) {
    case Trigger::kStart: return "start";
    case Trigger::kStageSucceeded: return "stage-succeeded";
    case Trigger::kStageRetried: return "stage-retried";
    case Trigger::kStageFailed: return "stage-failed";
    case Trigger::kCancel: return "cancel";
    case Trigger::kResume: return "resume";
  }
  return "unknown";
}

const std::vector<v1::Stage>& canonical_stages() {
  static const std::vector<v1::Stage> stages = {v1::STAGE_TARGETMIX, v1::STAGE_PSEUDO_LABEL,
                                                v1::STAGE_ADVMIX, v1::STAGE_EVALUATE};
  return stages;
}

const char* stage_name(v1::Stage stage) {
  switch (stage) {
    case v1::STAGE_TARGETMIX: return "targetmix";
    case v1::STAGE_PSEUDO_LABEL: return "pseudo_label";
    case v1::STAGE_ADVMIX: return "advmix";
    case v1::STAGE_EVALUATE: return "evaluate";
    default: return "unspecified";
  }
}

std::optional<v1::Stage> parse_stage(std::string_view name) {
  std::string n = lower(name);
  std::replace(n.begin(), n.end(), '-', '_');
  for (const v1::Stage s : canonical_stages()) {
    if (n == stage_name(s)) return s;
  }
  return std::nullopt;
}

const char* state_name(v1::ExperimentState state) {
  switch (state) {
    case v1::EXPERIMENT_STATE_QUEUED: return "QUEUED";
    case v1::EXPERIMENT_STATE_TARGETMIX: return "TARGETMIX";
    case v1::EXPERIMENT_STATE_PSEUDO_LABEL: return "PSEUDO_LABEL";
    case v1::EXPERIMENT_STATE_ADVMIX: return "ADVMIX";
    case v1::EXPERIMENT_STATE_EVALUATE: return "EVALUATE";
    case v1::EXPERIMENT_STATE_SUCCEEDED: return "SUCCEEDED";
    case v1::EXPERIMENT_STATE_FAILED: return "FAILED";
    case v1::EXPERIMENT_STATE_CANCELLED: return "CANCELLED";
    default: return "UNSPECIFIED";
  }
}

std::optional<v1::ExperimentState> parse_state(std::string_view name) {
  const std::string n = lower(name);
  for (int v = v1::EXPERIMENT_STATE_QUEUED; v <= v1::EXPERIMENT_STATE_CANCELLED; ++v) {
    const auto state = static_cast<v1::ExperimentState>(v);
    if (n == lower(state_name(state))) return state;
  }
  return std::nullopt;
}

bool is_final(v1::ExperimentState state) {
  return state == v1::EXPERIMENT_STATE_SUCCEEDED || state == v1::EXPERIMENT_STATE_FAILED ||
         state == v1::EXPERIMENT_STATE_CANCELLED;
}

v1::ExperimentState state_of_stage(v1::Stage stage) {
  switch (stage) {
    case v1::STAGE_TARGETMIX: return v1::EXPERIMENT_STATE_TARGETMIX;
    case v1::STAGE_PSEUDO_LABEL: return v1::EXPERIMENT_STATE_PSEUDO_LABEL;
    case v1::STAGE_ADVMIX: return v1::EXPERIMENT_STATE_ADVMIX;
    case v1::STAGE_EVALUATE: return v1::EXPERIMENT_STATE_EVALUATE;
    default: throw std::invalid_argument("state_of_stage: not a stage");
  }
}

v1::Stage stage_of_state(v1::ExperimentState state) {
  switch (state) {
    case v1::EXPERIMENT_STATE_TARGETMIX: return v1::STAGE_TARGETMIX;
    case v1::EXPERIMENT_STATE_PSEUDO_LABEL: return v1::STAGE_PSEUDO_LABEL;
    case v1::EXPERIMENT_STATE_ADVMIX: return v1::STAGE_ADVMIX;
    case v1::EXPERIMENT_STATE_EVALUATE: return v1::STAGE_EVALUATE;
    default: return v1::STAGE_UNSPECIFIED;
  }
}

void validate_stage_order(const std::vector<v1::Stage>& stages) {
  if (stages.empty()) throw std::invalid_argument("the plan has no stages");
  int previous = -1;
  bool pseudo_label = false;
  for (std::size_t i = 0; i < stages.size(); ++i) {
    const int index = canonical_index(stages[i]);
    if (index < 0) {
      throw std::invalid_argument("stage " + std::to_string(i) + " is not a stage");
    }
    if (index <= previous) {
      throw std::invalid_argument(std::string("stage '") + stage_name(stages[i]) +
                                  "' is repeated or out of order (the order is targetmix, "
                                  "pseudo_label, advmix, evaluate)");
    }
    if (stages[i] == v1::STAGE_ADVMIX && !pseudo_label) {
      throw std::invalid_argument("stage 'advmix' needs 'pseudo_label' before it");
    }
    pseudo_label = pseudo_label || stages[i] == v1::STAGE_PSEUDO_LABEL;
    previous = index;
  }
}

std::optional<v1::ExperimentState> next_state(v1::ExperimentState from, Trigger trigger,
                                              const std::vector<v1::Stage>& stages) {
  validate_stage_order(stages);
  if (is_final(from)) return std::nullopt;
  if (from != v1::EXPERIMENT_STATE_QUEUED) {
    const v1::Stage stage = stage_of_state(from);
    if (stage == v1::STAGE_UNSPECIFIED) return std::nullopt;  // not a state at all
    if (std::find(stages.begin(), stages.end(), stage) == stages.end()) return std::nullopt;
  }
  const bool queued = from == v1::EXPERIMENT_STATE_QUEUED;
  switch (trigger) {
    case Trigger::kStart:
      if (!queued) return std::nullopt;
      return state_of_stage(stages.front());
    case Trigger::kStageSucceeded: {
      if (queued) return std::nullopt;
      const auto it = std::find(stages.begin(), stages.end(), stage_of_state(from));
      if (it + 1 == stages.end()) return v1::EXPERIMENT_STATE_SUCCEEDED;
      return state_of_stage(*(it + 1));
    }
    case Trigger::kStageRetried:
      if (queued) return std::nullopt;
      return from;
    case Trigger::kStageFailed: return v1::EXPERIMENT_STATE_FAILED;
    case Trigger::kCancel: return v1::EXPERIMENT_STATE_CANCELLED;
    case Trigger::kResume: return std::nullopt;  // from a final state only: resumed_state
  }
  return std::nullopt;
}

std::optional<v1::ExperimentState> resumed_state(v1::ExperimentState from, v1::Stage stage,
                                                 const std::vector<v1::Stage>& stages) {
  validate_stage_order(stages);
  if (from != v1::EXPERIMENT_STATE_FAILED && from != v1::EXPERIMENT_STATE_CANCELLED) return std::nullopt;
  if (stage == v1::STAGE_UNSPECIFIED) return v1::EXPERIMENT_STATE_QUEUED;
  if (std::find(stages.begin(), stages.end(), stage) == stages.end()) return std::nullopt;
  return state_of_stage(stage);
}

}  // namespace toda::server
