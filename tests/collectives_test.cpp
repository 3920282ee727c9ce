// Collectives through toda's process group, across real processes: a 2-rank
// Gloo all-reduce on loopback (CPU) and a 1-GPU NCCL all-reduce (GPU only);
// a rank whose peer stalls (joined, then silent, as a SIGSTOPped rank) or
// never comes leaves the wait when interrupted, long before the timeout.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <string>
#include <vector>

#include "client/child_process.h"
#include "server/rendezvous.h"

namespace {

std::string tool() {
  const char* dir = std::getenv("TODA_BIN_DIR");
  return std::string(dir ? dir : "bin") + "/toda-collective-check";
}

std::vector<int> run_group(const std::string& backend, int world, std::vector<std::string> extra = {}) {
  const auto rdv = toda::server::allocate_group_rendezvous("127.0.0.1", "test", backend, 0, world);
  std::vector<toda::client::ChildProcess> ranks;
  for (int r = 0; r < world; ++r) {
    std::vector<std::string> argv{tool(), "--backend", backend, "--rank", std::to_string(r),
                                  "--world-size", std::to_string(world), "--port",
                                  std::to_string(rdv.port), "--prefix", rdv.prefix,
                                  "--elements", "100003", "--timeout", "30"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    ranks.emplace_back(argv);
  }
  std::vector<int> codes;
  for (auto& p : ranks) {
    const auto code = p.wait_for(std::chrono::seconds(90));
    codes.push_back(code ? *code : -1);
  }
  return codes;
}

bool has_gpu() {
  // The test binary carries no LibTorch; ask the driver's device nodes.
  return std::system("nvidia-smi -L > /dev/null 2>&1") == 0;
}

TEST(Collectives, GlooAllReduceAcrossTwoProcesses) {
  EXPECT_EQ(run_group("gloo", 2), (std::vector<int>{0, 0}));
}

TEST(Collectives, GlooAllReduceAcrossThreeProcesses) {
  EXPECT_EQ(run_group("gloo", 3), (std::vector<int>{0, 0, 0}));
}

TEST(Collectives, AMissingRankTimesOutWithAnError) {
  // World of 2 but only rank 0 starts: the rendezvous must fail, not hang.
  const auto rdv = toda::server::allocate_group_rendezvous("127.0.0.1", "test", "lonely", 0, 2);
  toda::client::ChildProcess rank0({tool(), "--backend", "gloo", "--rank", "0", "--world-size", "2",
                                    "--port", std::to_string(rdv.port), "--timeout", "3"});
  const auto code = rank0.wait_for(std::chrono::seconds(60));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 2);
}

// Seconds until `p` exits, and its code (-1: not within `limit`).
std::pair<double, int> exit_of(toda::client::ChildProcess& p, std::chrono::seconds limit) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto code = p.wait_for(limit);
  return {std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), code ? *code : -1};
}

TEST(Collectives, AnInterruptEndsAnAllReduceBlockedOnAStalledPeer) {
  // Rank 1 joins and then stays silent; rank 0's all-reduce would block for
  // the 60 s timeout. Interrupted 1.5 s after its start, it must leave the
  // wait (exit code 3) within the 100 ms poll plus start-up.
  const auto rdv = toda::server::allocate_group_rendezvous("127.0.0.1", "test", "stall", 0, 2);
  const std::vector<std::string> common{tool(), "--backend", "gloo", "--world-size", "2", "--port",
                                        std::to_string(rdv.port), "--prefix", rdv.prefix, "--timeout", "60",
                                        "--elements", "1000"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> argv = common;
    argv.insert(argv.end(), extra.begin(), extra.end());
    return argv;
  };
  toda::client::ChildProcess stalled(with({"--rank", "1", "--stall"}));
  toda::client::ChildProcess rank0(with({"--rank", "0", "--interrupt-after-ms", "1500"}));
  const auto [seconds, code] = exit_of(rank0, std::chrono::seconds(50));
  EXPECT_EQ(code, 3) << "rank 0 did not end with CollectiveInterrupted";
  EXPECT_LT(seconds, 20.0) << "rank 0 stayed blocked towards the 60 s collective timeout";
  stalled.kill();
}

TEST(Collectives, AnInterruptEndsARendezvousWaitingForAMissingRank) {
  const auto rdv = toda::server::allocate_group_rendezvous("127.0.0.1", "test", "absent", 0, 2);
  toda::client::ChildProcess rank0({tool(), "--backend", "gloo", "--rank", "0", "--world-size", "2", "--port",
                                    std::to_string(rdv.port), "--timeout", "60", "--interrupt-after-ms", "1000"});
  const auto [seconds, code] = exit_of(rank0, std::chrono::seconds(50));
  EXPECT_EQ(code, 3);
  EXPECT_LT(seconds, 20.0);
}

TEST(Collectives, NcclAllReduceOnOneGpu) {
  if (!has_gpu()) GTEST_SKIP() << "no GPU on this machine (nvidia-smi -L failed)";
  EXPECT_EQ(run_group("nccl", 1), (std::vector<int>{0}));
}

}  // namespace
