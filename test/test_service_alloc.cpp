// The fleet manager's steady-state loop allocates nothing on its own thread: malloc is interposed
// (as in test_allocations.cpp) and counted on the manager's thread only, between two updates well
// after every drone joined and the mission's targets arrived. The loop includes the waitset wait,
// the takes (loans), the checks, the solve and the dds_writes of commands, status and plans.
// Cyclone's own threads (receive, timed events, GC) are not counted: they are not the loop.
// dds_write allocates inside Cyclone (a serdata per sample): counted apart and excluded.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/socket.h>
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
// Datagrams sent on the manager's thread (sendmsg/sendto interposed below) while t_count_sends is
// set, and how many of them were sent inside dds_write_flush / dds_write.
thread_local bool t_count_sends = false;
thread_local int t_in_flush = 0, t_in_command_write = 0;
long g_sends = 0, g_sends_in_flush = 0, g_sends_in_command_write = 0, g_command_writes = 0,
     g_flushes = 0;
void countSend() {
  if (!t_count_sends) return;
  ++g_sends;
  if (t_in_flush > 0) ++g_sends_in_flush;
  if (t_in_command_write > 0) ++g_sends_in_command_write;
}
bool isCommandWriter(dds_entity_t writer) {
  char name[128] = {0};
  if (dds_get_name(dds_get_topic(writer), name, sizeof name) < 0) return false;
  return fleetmpc::service::TopicNames{}.command() == name;
}
}  // namespace

extern "C" {
// The executable's definitions take precedence over libddsc's: count around the real calls.
dds_return_t dds_write(dds_entity_t writer, const void* data) {
  using Fn = dds_return_t (*)(dds_entity_t, const void*);
  static const Fn real = reinterpret_cast<Fn>(dlsym(RTLD_NEXT, "dds_write"));
  const long before = g_allocations;
  const bool command = t_count_sends && isCommandWriter(writer);
  t_in_command_write += command;
  const dds_return_t r = real(writer, data);
  t_in_command_write -= command;
  if (t_count_this_thread) g_in_write += g_allocations - before;
  g_command_writes += command;
  return r;
}
void dds_write_flush(dds_entity_t writer) {
  using Fn = void (*)(dds_entity_t);
  static const Fn real = reinterpret_cast<Fn>(dlsym(RTLD_NEXT, "dds_write_flush"));
  ++t_in_flush;
  real(writer);
  --t_in_flush;
  if (t_count_sends) ++g_flushes;
}
// Cyclone's UDP transport sends with sendmsg (ddsrt_sendmsg); sendto too, to be sure none is
// missed.
ssize_t sendmsg(int fd, const struct msghdr* msg, int flags) {
  using Fn = ssize_t (*)(int, const struct msghdr*, int);
  static const Fn real = reinterpret_cast<Fn>(dlsym(RTLD_NEXT, "sendmsg"));
  countSend();
  return real(fd, msg, flags);
}
ssize_t sendto(int fd, const void* buf, size_t len, int flags, const struct sockaddr* to,
               socklen_t tolen) {
  using Fn = ssize_t (*)(int, const void*, size_t, int, const struct sockaddr*, socklen_t);
  static const Fn real = reinterpret_cast<Fn>(dlsym(RTLD_NEXT, "sendto"));
  countSend();
  return real(fd, buf, len, flags, to, tolen);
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

// The swap of four drones on `domain`: a `fleetmpc sim` and a `fleetmpc mission` process started
// into `children`, and the manager's configuration (the fleet_swap4.yaml fleet) for this process.
fleetmpc::service::FleetConfig startSwap4(int domain, Children* children) {
  fleetmpc::service::clearStopRequest();  // a test before this one may have stopped its loop
  setenv("CYCLONEDDS_URI", ("file://" + kConfig + "/cyclonedds-loopback.xml").c_str(), 1);
  fleetmpc::service::FleetConfig c =
      fleetmpc::service::loadFleetConfig(kConfig + "/fleet_swap4.yaml");
  c.service.domain_id = domain;
  // A loaded machine may delay a state by more than the default 0.3 s: that would be a stale
  // transition (a rebuild, allocating), not the steady-state loop these tests are about.
  c.service.stale_after = 5.0;
  c.service.state_timeout = 10.0;
  const std::string d = std::to_string(domain);
  const pid_t sim = spawn({kCli, "sim", "--config", kConfig + "/fleet_swap4.yaml", "--domain", d,
                           "--duration", "30", "--quiet"});
  const pid_t mission = spawn({kCli, "mission", kConfig + "/missions/swap4.yaml", "--domain", d,
                               "--duration", "30", "--quiet"});
  children->pids = {mission, sim};
  return c;
}

}  // namespace

// Given four simulated drones (a `fleetmpc sim` process) swapping corners (a `fleetmpc mission`
// process), when the manager runs in this process with a journal and a `fleetmpc target` arrives
// at update 60 (drone 1's target again: the flight is the same), then updates 40 to 140 allocate
// nothing on the manager's thread outside Cyclone's dds_write, taking, journaling (the writer
// thread writes) and confirming that target included.
TEST(ServiceAllocations, ManagerSteadyStateLoopAllocatesNothing) {
  if (!fleetmpc::test_support::kAllocationsCounted)
    GTEST_SKIP() << "allocations are not counted under ASan";
  fleetmpc::test_support::g_count_all_threads = false;  // the manager's thread only
  Children children;
  const fleetmpc::service::FleetConfig c = startSwap4(68, &children);
  constexpr uint64_t kFrom = 40, kTo = 140, kTargetAt = 60;
  long counted = -1;
  const std::string journal =
      "/tmp/fleetmpc_alloc_journal_" + std::to_string(getpid()) + ".journal";
  std::atomic<uint64_t> updates{0};
  std::atomic<uint64_t> target_done_at{0};
  std::atomic<int> target_code{-1};
  // Not the manager's thread: spawns `fleetmpc target` at update kTargetAt and notes the update
  // by which it exited (with the manager's confirmation, i.e. after the journal write).
  std::thread client([&] {
    while (updates.load() < kTargetAt && !fleetmpc::service::stopRequested()) usleep(5000);
    if (fleetmpc::service::stopRequested()) return;
    const pid_t p = spawn({kCli, "target", "--drone", "1", "--pos", "2,2,1,0", "--domain", "68"});
    int st = 0;
    waitpid(p, &st, 0);
    target_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    target_done_at = updates.load();
  });
  fleetmpc::service::ManagerOptions o;
  o.duration_s = 25.0;
  o.quiet = true;
  o.journal_path = journal;
  o.after_update = [&](uint64_t n) {
    updates = n;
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
  client.join();
  std::remove(journal.c_str());
  ASSERT_GE(r.updates, kTo) << "the manager did not get to update " << kTo;
  EXPECT_EQ(target_code.load(), 0) << "the target was not confirmed";
  EXPECT_LT(target_done_at.load(), kTo) << "the target was not confirmed inside the window";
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

// Given four simulated drones swapping corners and the manager in this process, the commands of
// an update leave together: the command writer batches (Cyclone 0.10 copies the batch flag at
// writer creation, dds_support.cpp), so the update's dds_write_flush sends them in one datagram.
// One command write per update may send at once: the first sample after a control period carries
// the heartbeat Cyclone piggybacks on a reliable writer and goes out with it (measured: 160
// bytes, then 376 bytes in the flush). Were batching off, every command would be its own
// datagram inside dds_write and the flush would send nothing.
TEST(ServiceBatching, AnUpdatesCommandsLeaveTogether) {
  Children children;
  const fleetmpc::service::FleetConfig c = startSwap4(59, &children);
  constexpr uint64_t kFrom = 40, kTo = 90;
  fleetmpc::service::ManagerOptions o;
  o.duration_s = 25.0;
  o.quiet = true;
  o.after_update = [&](uint64_t n) {
    if (n == kFrom) {
      g_sends = g_sends_in_flush = g_sends_in_command_write = g_command_writes = g_flushes = 0;
      t_count_sends = true;
    } else if (n == kTo) {
      t_count_sends = false;
      fleetmpc::service::requestStop();
    }
  };
  const fleetmpc::service::ManagerReport r = fleetmpc::service::runFleetManager(c, o);
  t_count_sends = false;
  ASSERT_GE(r.updates, kTo) << "the manager did not get to update " << kTo;
  const long updates = static_cast<long>(kTo - kFrom);
  std::printf(
      "manager thread, %ld updates of 4 drones: %ld command writes, %ld flushes, %ld "
      "datagrams (%ld inside a flush, %ld inside a command write)\n",
      updates, g_command_writes, g_flushes, g_sends, g_sends_in_flush, g_sends_in_command_write);
  EXPECT_EQ(g_command_writes, 4 * updates);
  EXPECT_EQ(g_flushes, updates);
  EXPECT_LE(g_sends_in_command_write, updates) << "commands sent one by one: batching is off";
  // One datagram per flush: one reader (the simulator), loopback unicast.
  EXPECT_EQ(g_sends_in_flush, updates) << "the flush must send the update's commands";
}
