#include "server/experiment_state.h"

#include <gtest/gtest.h>

#include <map>
#include <tuple>

namespace toda::server {
namespace {

using S = v1::ExperimentState;
constexpr S kQueued = v1::EXPERIMENT_STATE_QUEUED;
constexpr S kTargetMix = v1::EXPERIMENT_STATE_TARGETMIX;
constexpr S kPseudoLabel = v1::EXPERIMENT_STATE_PSEUDO_LABEL;
constexpr S kAdvMix = v1::EXPERIMENT_STATE_ADVMIX;
constexpr S kEvaluate = v1::EXPERIMENT_STATE_EVALUATE;
constexpr S kSucceeded = v1::EXPERIMENT_STATE_SUCCEEDED;
constexpr S kFailed = v1::EXPERIMENT_STATE_FAILED;
constexpr S kCancelled = v1::EXPERIMENT_STATE_CANCELLED;

const std::vector<S> kAllStates = {v1::EXPERIMENT_STATE_UNSPECIFIED, kQueued, kTargetMix, kPseudoLabel, kAdvMix,
                                   kEvaluate, kSucceeded, kFailed, kCancelled};
const std::vector<Trigger> kAllTriggers = {Trigger::kStart, Trigger::kStageSucceeded, Trigger::kStageRetried,
                                           Trigger::kStageFailed, Trigger::kCancel};

using Table = std::map<std::pair<S, Trigger>, S>;

// Every (state, trigger) pair: the legal ones must give the table's state,
// all others must be refused.
void expect_exactly(const std::vector<v1::Stage>& plan, const Table& legal) {
  for (const S from : kAllStates) {
    for (const Trigger t : kAllTriggers) {
      const auto got = next_state(from, t, plan);
      const auto it = legal.find({from, t});
      if (it == legal.end()) {
        EXPECT_FALSE(got.has_value()) << state_name(from) << " + " << trigger_name(t) << " should be illegal, gave "
                                      << state_name(*got);
      } else {
        ASSERT_TRUE(got.has_value()) << state_name(from) << " + " << trigger_name(t) << " should be legal";
        EXPECT_EQ(*got, it->second) << state_name(from) << " + " << trigger_name(t);
      }
    }
  }
}

TEST(ExperimentState, FullPlanTransitions) {
  const std::vector<v1::Stage> plan = canonical_stages();
  Table legal = {
      {{kQueued, Trigger::kStart}, kTargetMix},
      {{kTargetMix, Trigger::kStageSucceeded}, kPseudoLabel},
      {{kPseudoLabel, Trigger::kStageSucceeded}, kAdvMix},
      {{kAdvMix, Trigger::kStageSucceeded}, kEvaluate},
      {{kEvaluate, Trigger::kStageSucceeded}, kSucceeded},
  };
  for (const S s : {kTargetMix, kPseudoLabel, kAdvMix, kEvaluate}) legal[{s, Trigger::kStageRetried}] = s;
  for (const S s : {kQueued, kTargetMix, kPseudoLabel, kAdvMix, kEvaluate}) {
    legal[{s, Trigger::kStageFailed}] = kFailed;
    legal[{s, Trigger::kCancel}] = kCancelled;
  }
  expect_exactly(plan, legal);
}

TEST(ExperimentState, SourceOnlyPlanSkipsTheDisabledStages) {
  const std::vector<v1::Stage> plan = {v1::STAGE_TARGETMIX, v1::STAGE_EVALUATE};
  Table legal = {
      {{kQueued, Trigger::kStart}, kTargetMix},
      {{kTargetMix, Trigger::kStageSucceeded}, kEvaluate},
      {{kEvaluate, Trigger::kStageSucceeded}, kSucceeded},
      {{kTargetMix, Trigger::kStageRetried}, kTargetMix},
      {{kEvaluate, Trigger::kStageRetried}, kEvaluate},
  };
  for (const S s : {kQueued, kTargetMix, kEvaluate}) {
    legal[{s, Trigger::kStageFailed}] = kFailed;
    legal[{s, Trigger::kCancel}] = kCancelled;
  }
  // PSEUDO_LABEL and ADVMIX are outside the plan: nothing is legal there.
  expect_exactly(plan, legal);
}

TEST(ExperimentState, EvaluateOnlyPlanStartsAtEvaluate) {
  const std::vector<v1::Stage> plan = {v1::STAGE_EVALUATE};
  EXPECT_EQ(next_state(kQueued, Trigger::kStart, plan), kEvaluate);
  EXPECT_EQ(next_state(kEvaluate, Trigger::kStageSucceeded, plan), kSucceeded);
  EXPECT_FALSE(next_state(kTargetMix, Trigger::kStageSucceeded, plan).has_value());
}

// Starting and succeeding every stage visits exactly the plan, in order, for
// every valid subset of the stages.
TEST(ExperimentState, EveryValidPlanWalksItsStagesInOrder) {
  int valid = 0;
  for (int mask = 1; mask < 16; ++mask) {
    std::vector<v1::Stage> plan;
    for (int i = 0; i < 4; ++i) {
      if (mask & (1 << i)) plan.push_back(canonical_stages()[i]);
    }
    const bool advmix_without_labels = (mask & 4) && !(mask & 2);
    if (advmix_without_labels) {
      EXPECT_THROW(validate_stage_order(plan), std::invalid_argument);
      EXPECT_THROW(next_state(kQueued, Trigger::kStart, plan), std::invalid_argument);
      continue;
    }
    ++valid;
    std::vector<v1::Stage> visited;
    auto state = next_state(kQueued, Trigger::kStart, plan);
    while (state && !is_final(*state)) {
      visited.push_back(stage_of_state(*state));
      state = next_state(*state, Trigger::kStageSucceeded, plan);
    }
    ASSERT_TRUE(state.has_value());
    EXPECT_EQ(*state, kSucceeded);
    EXPECT_EQ(visited, plan);
  }
  EXPECT_EQ(valid, 11);  // 15 non-empty subsets, 4 of them have advmix without pseudo_label
}

TEST(ExperimentState, RejectsMalformedPlans) {
  EXPECT_THROW(validate_stage_order({}), std::invalid_argument);
  EXPECT_THROW(validate_stage_order({v1::STAGE_EVALUATE, v1::STAGE_TARGETMIX}), std::invalid_argument);
  EXPECT_THROW(validate_stage_order({v1::STAGE_TARGETMIX, v1::STAGE_TARGETMIX}), std::invalid_argument);
  EXPECT_THROW(validate_stage_order({v1::STAGE_TARGETMIX, v1::STAGE_UNSPECIFIED}), std::invalid_argument);
  EXPECT_THROW(validate_stage_order({v1::STAGE_TARGETMIX, v1::STAGE_ADVMIX}), std::invalid_argument);
  EXPECT_NO_THROW(validate_stage_order({v1::STAGE_PSEUDO_LABEL, v1::STAGE_ADVMIX}));
  try {
    validate_stage_order({v1::STAGE_ADVMIX, v1::STAGE_PSEUDO_LABEL});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("pseudo_label"), std::string::npos) << e.what();
  }
}

TEST(ExperimentState, NamesRoundTrip) {
  for (const v1::Stage s : canonical_stages()) EXPECT_EQ(parse_stage(stage_name(s)), s);
  EXPECT_EQ(parse_stage("Pseudo-Label"), v1::STAGE_PSEUDO_LABEL);
  EXPECT_FALSE(parse_stage("mixup").has_value());
  for (const S s : kAllStates) {
    if (s == v1::EXPERIMENT_STATE_UNSPECIFIED) continue;
    EXPECT_EQ(parse_state(state_name(s)), s);
  }
  EXPECT_EQ(parse_state("succeeded"), kSucceeded);
  EXPECT_FALSE(parse_state("unspecified").has_value());
  EXPECT_FALSE(parse_state("RUNNING").has_value());
  for (const S s : {kSucceeded, kFailed, kCancelled}) EXPECT_TRUE(is_final(s));
  for (const S s : {kQueued, kTargetMix, kPseudoLabel, kAdvMix, kEvaluate}) EXPECT_FALSE(is_final(s));
  for (const v1::Stage s : canonical_stages()) EXPECT_EQ(stage_of_state(state_of_stage(s)), s);
  EXPECT_EQ(stage_of_state(kQueued), v1::STAGE_UNSPECIFIED);
}

// A resume leaves only FAILED or CANCELLED, into the state of the stage it
// stopped in (QUEUED when none had started), and only for a planned stage;
// next_state never allows it (it needs the stage).
TEST(ExperimentState, ResumeLeavesOnlyFailedOrCancelledIntoAPlannedStage) {
  const std::vector<v1::Stage> plan = {v1::STAGE_TARGETMIX, v1::STAGE_EVALUATE};
  for (const S from : {kFailed, kCancelled}) {
    EXPECT_EQ(resumed_state(from, v1::STAGE_TARGETMIX, plan), kTargetMix);
    EXPECT_EQ(resumed_state(from, v1::STAGE_EVALUATE, plan), kEvaluate);
    EXPECT_EQ(resumed_state(from, v1::STAGE_UNSPECIFIED, plan), kQueued);
    EXPECT_FALSE(resumed_state(from, v1::STAGE_ADVMIX, plan).has_value());  // not in the plan
  }
  for (const S from : kAllStates) {
    EXPECT_FALSE(next_state(from, Trigger::kResume, plan).has_value()) << state_name(from);
    if (from == kFailed || from == kCancelled) continue;
    EXPECT_FALSE(resumed_state(from, v1::STAGE_TARGETMIX, plan).has_value()) << state_name(from);
  }
  EXPECT_STREQ(trigger_name(Trigger::kResume), "resume");
}

}  // namespace
}  // namespace toda::server
