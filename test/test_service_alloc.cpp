// The fleet manager's steady-state loop allocates nothing on its own thread: malloc is interposed
// (as in test_allocations.cpp) and counted on the manager's thread only, between two updates well
// after every drone joined and the mission's targets arrived. The loop includes the waitset wait,
// the takes (loans), the checks, the solve and the dds_writes of commands, status and plans.
// Cyclone's own threads (receive, timed events, GC) are not counted: they are not the loop.
// dds_write allocates inside Cyclone (a serdata per sample): counted apart and excluded.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <dds/dds.h>
#include <dlfcn.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include "dds_support.hpp"
#include "fleet_manager.hpp"
#include "service_config.hpp"

#include "allocation_counter.hpp"

using fleetmpc::test_support::g_allocations;
using fleetmpc::test_support::t_count_this_thread;

namespace {
// Allocations made inside Cyclone's dds_write / dds_take on the manager's thread (interposed
// below), to tell the library's share from the manager's own.
long g_in_write = 0, g_in_take = 0;
}  // namespace

extern "C" {
// The executable's definitions take precedence over libddsc's: count around the real calls.
dds_return_t dds_write(dds_entity_t writer, const void* data) {
  using Fn = dds_return_t (*)(dds_entity_t, const void*);
  static const Fn real = reinterpret_cast<Fn>(dlsym(RTLD_NEXT, "dds_write"));
  const long before = g_allocations;
  const dds_return_t r = real(writer, data);
  if (t_count_this_thread) g_in_write += g_allocations - before;
  return r;
}
dds_return_t dds_take(dds_entity_t reader, void** buf, dds_sample_info_t* si, size_t bufsz,
                      uint32_t maxs) {
  using Fn = dds_return_t (*)(dds_entity_t, void**, dds_sample_info_t*, size_t, uint32_t);
  static const Fn real = reinterpret_cast<Fn>(dlsym(RTLD_NEXT, "dds_take"));
  const long before = g_allocations;
  const dds_return_t r = real(reader, buf, si, bufsz, maxs);
  if (t_count_this_thread) g_in_take += g_allocations - before;
  return r;
}
}

namespace {

const std::string kCli = FLEETMPC_CLI;
const std::string kConfig = FLEETMPC_CONFIG_DIR;

pid_t spawn(const std::vector<std::string>& args) {
  const pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

// Stops a child: SIGTERM, then SIGKILL if it has not exited within 5 s.
void stop(pid_t pid) {
  if (pid <= 0) return;
  kill(pid, SIGTERM);
  int st = 0;
  for (int i = 0; i < 250; ++i) {
    if (waitpid(pid, &st, WNOHANG) == pid) return;
    usleep(20000);
  }
  kill(pid, SIGKILL);
  waitpid(pid, &st, 0);
}

// The children of a test, stopped however the test ends (an assertion or an exception included).
struct Children {
  std::vector<pid_t> pids;
  ~Children() {
    for (pid_t p : pids) stop(p);
  }
};

}  // namespace

// Given four simulated drones (a `fleetmpc sim` process) swapping corners (a `fleetmpc mission`
// process), when the manager runs in this process, then updates 40 to 140 allocate nothing on
// the manager's thread outside Cyclone's dds_write.
TEST(ServiceAllocations, ManagerSteadyStateLoopAllocatesNothing) {
  if (!fleetmpc::test_support::kAllocationsCounted)
    GTEST_SKIP() << "allocations are not counted under ASan";
  fleetmpc::test_support::g_count_all_threads = false;  // the manager's thread only
  setenv("CYCLONEDDS_URI", ("file://" + kConfig + "/cyclonedds-loopback.xml").c_str(), 1);
  const std::string domain = "68";
  fleetmpc::service::FleetConfig c =
      fleetmpc::service::loadFleetConfig(kConfig + "/fleet_swap4.yaml");
  c.service.domain_id = 68;
  // A loaded machine may delay a state by more than the default 0.3 s: that would be a stale
  // transition (a rebuild, allocating), not the steady-state loop this test is about.
  c.service.stale_after = 5.0;
  c.service.state_timeout = 10.0;
  Children children;
  const pid_t sim = spawn({kCli, "sim", "--config", kConfig + "/fleet_swap4.yaml", "--domain",
                           domain, "--duration", "30", "--quiet"});
  const pid_t mission = spawn({kCli, "mission", kConfig + "/missions/swap4.yaml", "--domain",
                               domain, "--duration", "30", "--quiet"});
  children.pids = {mission, sim};
  constexpr uint64_t kFrom = 40, kTo = 140;
  long counted = -1;
  fleetmpc::service::ManagerOptions o;
  o.duration_s = 25.0;
  o.quiet = true;
  o.after_update = [&](uint64_t n) {
    if (n == kFrom) {
      g_allocations = 0;
      g_in_write = g_in_take = 0;
      t_count_this_thread = true;
    } else if (n == kTo) {
      t_count_this_thread = false;
      counted = g_allocations;
      fleetmpc::service::requestStop();
    }
  };
  const fleetmpc::service::ManagerReport r = fleetmpc::service::runFleetManager(c, o);
  t_count_this_thread = false;
  ASSERT_GE(r.updates, kTo) << "the manager did not get to update " << kTo;
  EXPECT_EQ(r.rebuilds, 1u) << "membership changed during the check";
  std::printf(
      "manager thread: %ld allocations in updates %llu..%llu (4 drones, 10 Hz), %ld of "
      "them in dds_write, %ld in dds_take\n",
      counted, static_cast<unsigned long long>(kFrom), static_cast<unsigned long long>(kTo),
      g_in_write, g_in_take);
  // Cyclone 0.10.2 allocates a serialised sample (serdata) inside every dds_write (measured: ~8
  // per update for 4 commands, 1 status and 4 plans); the C API offers no way around it without
  // shared-memory loans (iceoryx, not in Debian's build). Everything else allocates nothing.
  EXPECT_EQ(counted - g_in_write, 0) << "allocations outside dds_write";
  EXPECT_EQ(g_in_take, 0) << "dds_take with loans should not allocate";
}
