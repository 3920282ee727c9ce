#include "server/scheduler.h"

#include <gtest/gtest.h>

#include <map>
#include <set>

namespace toda::server {
namespace {

IdleWorker trainer(const std::string& id, const std::string& host, int gpus = 0) {
  return {id, v1::WORKER_ROLE_TRAINER, host, gpus};
}
IdleWorker augmenter(const std::string& id, const std::string& host) {
  return {id, v1::WORKER_ROLE_AUGMENTER, host, 0};
}
PendingStage stage(const std::string& experiment, int trainers, int augmenters, int gpus = 0) {
  PendingStage p;
  p.experiment_id = experiment;
  p.need.stage = v1::STAGE_TARGETMIX;
  p.need.trainers = trainers;
  p.need.augmenters = augmenters;
  p.need.gpus_per_trainer = gpus;
  return p;
}

TEST(Scheduler, AllRanksOrNothing) {
  const std::vector<IdleWorker> idle = {trainer("t1", "a"), augmenter("a1", "a"), augmenter("a2", "a")};
  EXPECT_TRUE(schedule({stage("e1", 2, 2)}, idle).empty());  // one trainer short
  EXPECT_TRUE(schedule({stage("e1", 1, 3)}, idle).empty());  // one augmenter short
  const auto placed = schedule({stage("e1", 1, 2)}, idle);
  ASSERT_EQ(placed.size(), 1u);
  EXPECT_EQ(placed[0].trainers, (std::vector<std::string>{"t1"}));
  EXPECT_EQ(placed[0].augmenters.size(), 2u);
}

TEST(Scheduler, EachWorkerIsUsedOnceAndBackfillIsOptional) {
  const std::vector<IdleWorker> idle = {trainer("t1", "a"), trainer("t2", "a"), trainer("t3", "b"),
                                        augmenter("a1", "a")};
  // e1 needs 4 trainers (cannot fit), e2 and e3 need 1 each, e4 needs the augmenter twice over.
  const std::vector<PendingStage> pending = {stage("e1", 4, 0), stage("e2", 1, 1), stage("e3", 2, 0),
                                             stage("e4", 1, 1)};
  const auto placed = schedule(pending, idle);
  ASSERT_EQ(placed.size(), 2u);
  EXPECT_EQ(placed[0].experiment_id, "e2");
  EXPECT_EQ(placed[1].experiment_id, "e3");
  std::set<std::string> used;
  for (const auto& p : placed) {
    for (const auto& w : p.trainers) EXPECT_TRUE(used.insert(w).second) << w;
    for (const auto& w : p.augmenters) EXPECT_TRUE(used.insert(w).second) << w;
  }
  SchedulerOptions fifo;
  fifo.backfill = false;
  EXPECT_TRUE(schedule(pending, idle, fifo).empty());  // e1 blocks the queue
}

TEST(Scheduler, PacksRanksOntoFewHostsAndRespectsGpus) {
  const std::vector<IdleWorker> idle = {trainer("t1", "x", 1), trainer("t2", "y", 1), trainer("t3", "y", 1),
                                        trainer("t4", "z", 0), trainer("t5", "y", 1)};
  const auto placed = schedule({stage("e", 3, 0, 1)}, idle);
  ASSERT_EQ(placed.size(), 1u);
  EXPECT_EQ(placed[0].trainers, (std::vector<std::string>{"t2", "t3", "t5"}));  // all on y
  EXPECT_TRUE(schedule({stage("e", 5, 0, 1)}, idle).empty());                   // t4 has no GPU
  EXPECT_EQ(schedule({stage("e", 5, 0, 0)}, idle).size(), 1u);
}

TEST(Scheduler, AugmentersComeFromTheirTrainersHost) {
  const std::vector<IdleWorker> idle = {trainer("t1", "x"), trainer("t2", "x"), trainer("t3", "y"),
                                        trainer("t4", "y"), augmenter("a1", "y"), augmenter("a2", "y"),
                                        augmenter("a3", "x"), augmenter("a4", "x")};
  const auto placed = schedule({stage("e", 4, 4)}, idle);
  ASSERT_EQ(placed.size(), 1u);
  std::map<std::string, std::string> host = {{"t1", "x"}, {"t2", "x"}, {"t3", "y"}, {"t4", "y"},
                                             {"a1", "y"}, {"a2", "y"}, {"a3", "x"}, {"a4", "x"}};
  // With 4 ranks and 4 augmenters, augmenter i feeds rank i: same host each time.
  for (int i = 0; i < 4; ++i) EXPECT_EQ(host[placed[0].augmenters[i]], host[placed[0].trainers[i]]) << i;
}

TEST(Scheduler, AugmenterPairsCoverBothSidesEvenly) {
  for (int n = 1; n <= 6; ++n) {
    for (int m = 0; m <= 7; ++m) {
      const auto pairs = augmenter_pairs(n, m);
      if (m == 0) {
        EXPECT_TRUE(pairs.empty());
        continue;
      }
      std::map<int, int> per_rank, per_aug;
      std::set<std::pair<int, int>> unique(pairs.begin(), pairs.end());
      EXPECT_EQ(unique.size(), pairs.size()) << n << "x" << m;
      for (const auto& [r, a] : pairs) {
        ASSERT_GE(r, 0);
        ASSERT_LT(r, n);
        ASSERT_GE(a, 0);
        ASSERT_LT(a, m);
        ++per_rank[r];
        ++per_aug[a];
      }
      EXPECT_EQ(static_cast<int>(per_rank.size()), n);
      EXPECT_EQ(static_cast<int>(per_aug.size()), m);
      auto spread = [](const std::map<int, int>& c) {
        int lo = 1 << 30, hi = 0;
        for (const auto& kv : c) lo = std::min(lo, kv.second), hi = std::max(hi, kv.second);
        return hi - lo;
      };
      EXPECT_LE(spread(per_rank), 1) << n << "x" << m;
      EXPECT_LE(spread(per_aug), 1) << n << "x" << m;
    }
  }
  // Hand case: 2 ranks, 3 augmenters.
  EXPECT_EQ(augmenter_pairs(2, 3), (std::vector<std::pair<int, int>>{{0, 0}, {1, 1}, {0, 2}}));
}

}  // namespace
}  // namespace toda::server
