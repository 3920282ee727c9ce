// The experiment state machine: QUEUED -> TARGETMIX -> PSEUDO_LABEL -> ADVMIX
// -> EVALUATE -> SUCCEEDED, with FAILED and CANCELLED reachable from every
// state that is not final. An experiment visits only the stages its plan
// lists (a source-only baseline runs TARGETMIX and EVALUATE), always in this
// canonical order.
//
// `next_state` is a pure function: the coordinator asks it before every state
// change and refuses the change when it answers "illegal", so no code path can
// move an experiment outside this graph.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "toda/v1/experiments.pb.h"

namespace toda::server {

// What happened to an experiment.
enum class Trigger {
  kStart,           // its first stage was scheduled onto a group
  kStageSucceeded,  // every rank of the current stage completed it
  kStageRetried,    // the current stage's attempt failed and a new one is queued
  kStageFailed,     // the experiment failed for good (attempts exhausted, bad config)
  kCancel,          // a CancelExperiment call
  kResume,          // a ResumeExperiment call (see resumed_state)
};

const char* trigger_name(Trigger trigger);

// The four stages in canonical order.
const std::vector<v1::Stage>& canonical_stages();

// "targetmix", "pseudo_label", "advmix", "evaluate"; "unspecified" otherwise.
const char* stage_name(v1::Stage stage);
// Inverse of stage_name (also accepts "pseudo-label" and any letter case).
std::optional<v1::Stage> parse_stage(std::string_view name);

// "QUEUED", "TARGETMIX", ... "CANCELLED"; "UNSPECIFIED" otherwise.
const char* state_name(v1::ExperimentState state);
// Inverse of state_name, any letter case.
std::optional<v1::ExperimentState> parse_state(std::string_view name);

bool is_final(v1::ExperimentState state);
// The state an experiment is in while it runs `stage`.
v1::ExperimentState state_of_stage(v1::Stage stage);
// The stage of a stage state; STAGE_UNSPECIFIED for QUEUED and final states.
v1::Stage stage_of_state(v1::ExperimentState state);

// Checks a plan's stage list: non-empty, each stage at most once, in
// canonical order, and ADVMIX only after PSEUDO_LABEL (it trains on the
// pseudo-labels). Throws std::invalid_argument saying which rule failed.
void validate_stage_order(const std::vector<v1::Stage>& stages);

// The state after `trigger` fires in `from`, for an experiment whose plan is
// `stages` (which must pass validate_stage_order, else std::invalid_argument);
// std::nullopt when the transition is illegal:
//   kStart           QUEUED -> the plan's first stage
//   kStageSucceeded  stage S of the plan -> the plan's next stage, or SUCCEEDED after its last
//   kStageRetried    stage S of the plan -> S
//   kStageFailed     QUEUED or a stage of the plan -> FAILED
//   kCancel          QUEUED or a stage of the plan -> CANCELLED
// Nothing leaves a final state, and a stage state outside the plan is illegal
// for every trigger.
std::optional<v1::ExperimentState> next_state(v1::ExperimentState from, Trigger trigger,
                                              const std::vector<v1::Stage>& stages);

// The state a FAILED or CANCELLED experiment resumes in, when it stopped in
// `stage` (STAGE_UNSPECIFIED: before its first stage was scheduled): that
// stage's state, or QUEUED. std::nullopt when `from` is not FAILED or
// CANCELLED, or `stage` is not in the plan (next_state answers kResume
// with std::nullopt: it needs the stage).
std::optional<v1::ExperimentState> resumed_state(v1::ExperimentState from, v1::Stage stage,
                                                 const std::vector<v1::Stage>& stages);

}  // namespace toda::server
