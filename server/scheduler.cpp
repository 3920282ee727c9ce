#include "server/scheduler.h"

#include <algorithm>
#include <map>
#include <optional>

namespace toda::server {

namespace {

struct Pool {
  const std::vector<IdleWorker>& workers;
  std::vector<bool> used;
};

std::optional<Placement> place(const PendingStage& p, Pool& pool) {
  const auto& need = p.need;
  // Trainers: eligible ones, grouped by host, fullest host first.
  std::map<std::string, std::vector<std::size_t>> by_host;
  for (std::size_t i = 0; i < pool.workers.size(); ++i) {
    const auto& w = pool.workers[i];
    if (!pool.used[i] && w.role == v1::WORKER_ROLE_TRAINER && w.gpus >= need.gpus_per_trainer) {
      by_host[w.host].push_back(i);
    }
  }
  std::vector<std::pair<std::string, std::vector<std::size_t>>> hosts(by_host.begin(), by_host.end());
  for (auto& h : hosts) {
    std::sort(h.second.begin(), h.second.end(), [&](std::size_t a, std::size_t b) {
      return pool.workers[a].worker_id < pool.workers[b].worker_id;
    });
  }
  std::stable_sort(hosts.begin(), hosts.end(),
                   [](const auto& a, const auto& b) { return a.second.size() > b.second.size(); });
  std::vector<std::size_t> trainers;
  for (const auto& h : hosts) {
    for (const std::size_t i : h.second) {
      if (static_cast<int>(trainers.size()) < need.trainers) trainers.push_back(i);
    }
  }
  if (static_cast<int>(trainers.size()) < need.trainers) return std::nullopt;

  // Augmenters: on the host of the first rank each one serves, when possible.
  std::vector<std::size_t> free_augmenters;
  for (std::size_t i = 0; i < pool.workers.size(); ++i) {
    if (!pool.used[i] && pool.workers[i].role == v1::WORKER_ROLE_AUGMENTER) free_augmenters.push_back(i);
  }
  std::sort(free_augmenters.begin(), free_augmenters.end(), [&](std::size_t a, std::size_t b) {
    return pool.workers[a].worker_id < pool.workers[b].worker_id;
  });
  if (static_cast<int>(free_augmenters.size()) < need.augmenters) return std::nullopt;
  std::vector<int> first_rank(static_cast<std::size_t>(need.augmenters), -1);
  for (const auto& [rank, aug] : augmenter_pairs(need.trainers, need.augmenters)) {
    auto& r = first_rank[static_cast<std::size_t>(aug)];
    if (r < 0 || rank < r) r = rank;
  }
  std::vector<bool> taken(free_augmenters.size(), false);
  std::vector<std::size_t> augmenters;
  for (int a = 0; a < need.augmenters; ++a) {
    const std::string& host = pool.workers[trainers[static_cast<std::size_t>(first_rank[a])]].host;
    std::size_t pick = free_augmenters.size();
    for (std::size_t k = 0; k < free_augmenters.size(); ++k) {
      if (taken[k]) continue;
      if (pool.workers[free_augmenters[k]].host == host) {
        pick = k;
        break;
      }
      if (pick == free_augmenters.size()) pick = k;  // first free one, as a fallback
    }
    taken[pick] = true;
    augmenters.push_back(free_augmenters[pick]);
  }

  Placement out;
  out.experiment_id = p.experiment_id;
  out.stage = need.stage;
  out.generation = p.generation;
  for (const std::size_t i : trainers) {
    pool.used[i] = true;
    out.trainers.push_back(pool.workers[i].worker_id);
  }
  for (const std::size_t i : augmenters) {
    pool.used[i] = true;
    out.augmenters.push_back(pool.workers[i].worker_id);
  }
  return out;
}

}  // namespace

std::vector<Placement> schedule(const std::vector<PendingStage>& pending, const std::vector<IdleWorker>& idle,
                                const SchedulerOptions& options) {
  Pool pool{idle, std::vector<bool>(idle.size(), false)};
  std::vector<Placement> placements;
  for (const auto& p : pending) {
    if (auto placed = place(p, pool)) {
      placements.push_back(std::move(*placed));
    } else if (!options.backfill) {
      break;
    }
  }
  return placements;
}

std::vector<std::pair<int, int>> augmenter_pairs(int trainers, int augmenters) {
  std::vector<std::pair<int, int>> pairs;
  if (trainers <= 0 || augmenters <= 0) return pairs;
  const int n = std::max(trainers, augmenters);
  for (int k = 0; k < n; ++k) pairs.emplace_back(k % trainers, k % augmenters);
  return pairs;
}

}  // namespace toda::server
