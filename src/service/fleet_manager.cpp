#include "fleet_manager.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "dds_support.hpp"
#include "dynamic_fleet.hpp"
#include "fleetmpc/fleet/braking.hpp"
#include "fleetmpc/fleet/plan_check.hpp"
#include "fleetmpc/fleet/runner.hpp"
#include "journal.hpp"
#include "log_limiter.hpp"
#include "path_worker.hpp"
#include "sample_validation.hpp"

namespace fleetmpc::service {
namespace {

constexpr int kMaxDrones = 64;                     // FleetStatus.drones bound
constexpr int kMaxEvents = 16;                     // FleetStatus.events bound
constexpr int kMaxPlanPoints = 201;                // PredictedPlan.points bound
constexpr int kMaxAcks = 64;                       // FleetStatus.target_acks bound
constexpr uint64_t kAckAwaitsSubmit = UINT64_MAX;  // accepted, its journal write not yet submitted
constexpr int kTakeBatch = 64;
constexpr int64_t kTargetStartSlackNs = 1000;   // start times equal to an update time count as due
constexpr double kArenaEventToleranceM = 0.05;  // [m] beyond the walls before outside_arena

struct PendingTarget {
  int64_t start_ns = 0;
  Vec6 state = Vec6::Zero();
};

// Everything the manager knows about one configured drone.
struct DroneSlot {
  int spec = -1;
  int id = 0;
  bool joined = false;
  bool alive = false;  // its DDS instance has a live writer
  bool fresh = false;  // a state arrived since the last update
  bool stale = false;  // its state is older than stale_after
  // No state for state_timeout, or its writer gone: still an obstacle until it is heard again or
  // the operator removes it (a silent drone is never silently absent from the plan).
  bool lost = false;
  // While stale or lost: where it can be (from its last state and the last command it may have
  // received), computed once when the silence begins.
  bool has_envelope = false;
  SilentDroneEnvelope envelope;
  Vec4 last_cmd = Vec4::Zero();
  uint8_t last_mode = fleetmpc_msg_MODE_TRACKING;
  // Ownership (defence in depth, without DDS Security): one writer speaks for the drone, the
  // first whose sample was accepted, until it is gone (the instance lost its writers, or it was
  // silent for state_timeout). Another writer meanwhile is an intruder: the drone holds in hover
  // and is an obstacle until the intruder has been silent for state_timeout.
  bool has_owner = false;
  uint64_t owner = 0, intruder = 0;
  int64_t owner_heard_ns = 0, intruder_heard_ns = 0;
  bool duplicate = false;
  uint32_t intruder_samples = 0;
  Vec6 state = Vec6::Zero();
  uint64_t state_seq = 0;
  int64_t state_stamp_ns = 0;
  int64_t received_ns = 0;  // monotonic
  SequenceFilter state_filter, target_filter;
  uint32_t rejected = 0;
  bool outside_arena = false;  // its last state was outside the arena (events on the changes)
  Vec6 target = Vec6::Zero();
  bool has_target = false;
  bool target_from_client = false;  // `target` came from a target sample (journaled), not a hold
  std::array<PendingTarget, kMaxMissionSteps> pending{};
  int n_pending = 0;
  uint64_t cmd_seq = 0;
  // ROS 2 pose input: the previous pose, for the velocity estimate.
  bool has_pose = false;
  uint64_t pose_writer = 0;  // whose pose the last one was: velocities never mix two sources
  int64_t pose_stamp_ns = 0;
  Vec3 pose_pos = Vec3::Zero();
  uint64_t pose_seq = 0;
  Entity pose_reader, cmd_vel_writer;
  // Secured: the states of this drone's partition only (README "Security"), and whether a sample
  // there that named another drone was reported.
  Entity state_reader, health_reader;
  bool reported_foreign_state = false, reported_foreign_health = false;
  // Its bridge's DroneHealth (source bridge): on the floor (landed, emergency) the drone is out
  // of the plan and no obstacle; taking off or landing it is under the drone's own control:
  // silent (hover, an obstacle). A bridge that stops reporting for state_timeout makes it silent
  // too (its states may still come from the mocap, but nobody flies its commands).
  // A bridge without a telemetry link (link waiting or lost) hovers its drone whatever it is
  // sent (BridgeLogic::tick): planned as silent too, until the link is ok again.
  bool has_health = false;
  uint8_t health_flying = fleetmpc_msg_FLYING_UNKNOWN;
  uint8_t health_link = fleetmpc_msg_LINK_WAITING;
  double health_telemetry_age_s = -1.0;
  int64_t health_ns = 0;  // monotonic receipt
  bool grounded = false, transit = false, bridge_silent = false, link_down = false;
  // service.bridged_drones lists it and its bridge was never heard: its commands may have no one
  // to fly them, so it is planned silent until the first health sample.
  bool bridge_waiting = false;
  // One bridge speaks for the drone (the first heard, until it is silent for state_timeout); a
  // second one meanwhile (two bridges flying one drone: an operator's slip) makes it silent until
  // one of them is gone. Its samples are not used.
  uint64_t health_owner = 0, health_intruder = 0;
  int64_t health_owner_ns = 0, health_intruder_ns = 0;
  bool bridge_duplicate = false;
  bool reported_unlisted = false;  // has a bridge, not in service.bridged_drones (said once)
  // Map (issue 18): the global path to `target`, planned on the worker thread; until it exists
  // the drone holds where it was when the target came.
  bool has_planned_goal = false, path_wanted = false, path_failed = false;
  Vec3 planned_goal = Vec3::Zero(), hold = Vec3::Zero();
  uint64_t path_gen = 0;
  PathTracker tracker;
  std::vector<Vec3> path_buf;
  int blocked_updates = 0;
  double last_plan_t = -1e9;
  // Round parked and silent drones (as `run`, mapping's StallReplan): the pending request is such
  // a try, and the last carrot (the way ahead).
  StallReplan stall;
  bool path_around = false, path_wait = false;
  Vec3 carrot = Vec3::Zero();
  bool plan_unsafe = false;  // its last plan entered the keep-out (events on the changes)
};

// One target sample's answer, waiting for its update's status (and, when accepted and the
// manager journals, for the journal write of generation `gen`; 0: nothing to wait for).
struct QueuedAck {
  fleetmpc_msg_TargetAck ack{};
  uint64_t gen = 0;
};

class FleetManager {
 public:
  FleetManager(const FleetConfig& c, const ManagerOptions& o, const Journal* resumed)
      : cfg_(c),
        opt_(o),
        fleet_(c.scenario, c.drone_costs),
        dds_(c.service.domain_id, names(c), resolveSecurity(c.service, "manager")),
        predictor_(c.scenario.failsafe),
        braking_(c.scenario.failsafe) {
    period_ns_ = static_cast<int64_t>(std::llround(cfg_.controlPeriod() * 1e9));
    slots_.resize(cfg_.scenario.drones.size());
    for (std::size_t i = 0; i < slots_.size(); ++i) {
      slots_[i].spec = static_cast<int>(i);
      slots_[i].id = cfg_.scenario.drones[i].id;
    }
    if (resumed) {
      for (const JournalDrone& d : resumed->drones) {
        DroneSlot* s = slotById(d.id);
        if (!s) continue;  // resumeJournal dropped it already
        s->has_target = s->target_from_client = d.has_target;
        s->target = d.target;
        s->n_pending = static_cast<int>(std::min<std::size_t>(d.pending.size(), kMaxMissionSteps));
        for (int k = 0; k < s->n_pending; ++k)
          s->pending[k] = {d.pending[k].start_ns, d.pending[k].state};
      }
    }
    if (!opt_.journal_path.empty()) {
      journal_ = std::make_unique<JournalWriter>(opt_.journal_path);
      snapshot_ = std::make_unique<JournalSnapshot>();
    }
    member_specs_.reserve(kMaxDrones);
    member_slots_.reserve(kMaxDrones);
    stale_slots_.reserve(kMaxDrones);
    grounded_slots_.reserve(kMaxDrones);
    states_.reserve(kMaxDrones);
    obstacles_.reserve(kMaxDrones * SilentDroneEnvelope::kChainPoints +
                       cfg_.scenario.obstacles.size());
    member_models_.reserve(kMaxDrones);
    for (const DroneSpec& d : cfg_.scenario.drones) spec_models_.push_back(d.model.create());
    commands_.reserve(kMaxDrones);
    modes_.reserve(kMaxDrones);
    brake_.reserve(kMaxDrones);
    silent_envelopes_.reserve(kMaxDrones);
    braking_.reserve(kMaxDrones);
    solve_us_.reserve(1 << 16);
    if (cfg_.map) {
      map_ = cfg_.map.get();
      constexpr int kMaxBlockers = kMaxDrones * SilentDroneEnvelope::kChainPoints;
      if (map_->plan_paths) {
        paths_ = std::make_unique<PathWorker>(map_->planner, static_cast<int>(slots_.size()),
                                              kMaxBlockers);
      }
      StallReplanSettings stall;
      stall.pair_keep_out = slots_.size() > 1 ? cfg_.scenario.pair_avoidance.sigmoid.d : 0.0;
      stall.margin = map_->planner_settings.margin;
      stall.arrival_radius = kArrivalRadius;
      for (DroneSlot& s : slots_) s.stall = StallReplan(stall);
      nearby_.reserve(kMaxDrones);
      blockers_.reserve(kMaxBlockers);
      unsafe_.reserve(kMaxDrones);
      PlanCheckSettings pc;
      pc.stages = cfg_.scenario.solver.stages;
      pc.period = cfg_.controlPeriod();
      pc.map_below = map_->sigmoid.d - map_->plan_check_tolerance;
      pc.pair_below = slots_.size() > 1
                          ? cfg_.scenario.pair_avoidance.sigmoid.d - map_->plan_check_tolerance
                          : 0.0;
      pc.failsafe = cfg_.scenario.failsafe;
      plan_checker_ = std::make_unique<PlanChecker>(pc, mapClearance(*map_->field));
      plan_checker_->reserve(kMaxDrones);
      lookahead_ = map_->lookahead > 0.0 ? map_->lookahead
                   : cfg_.scenario.pair_avoidance.approach_distance > 0.0
                       ? cfg_.scenario.pair_avoidance.approach_distance
                       : 1.5;
    }
    createEndpoints();
  }

  ManagerReport run();

 private:
  static TopicNames names(const FleetConfig& c) {
    TopicNames n;
    n.prefix = c.service.topic_prefix;
    return n;
  }
  void createEndpoints();
  DroneSlot* slotById(int64_t id) {
    for (DroneSlot& s : slots_) {
      if (s.id == id) return &s;
    }
    return nullptr;
  }
  void event(int64_t drone, const char* code, const char* text);
  void takeStates();
  /// own: the slot whose partition `reader` reads (secured), null: any drone's states.
  void takeStates(dds_entity_t reader, DroneSlot* own);
  void takePoses(DroneSlot& slot);
  void acceptState(DroneSlot& slot, const fleetmpc_msg_DroneState& s, uint64_t writer);
  void takeTargets();
  void takeOperatorCommands();
  void takeHealth(int64_t now_ns);
  /// own: the slot whose partition `reader` reads (secured), null: any drone's health.
  void takeHealth(dds_entity_t reader, DroneSlot* own, int64_t now_ns);
  /// Age of a drone's state: since it was taken, and since its source timestamp where the clocks
  /// are shared (a sample that waited in a reader while the manager was stopped is old).
  int64_t stateAgeNs(const DroneSlot& s, int64_t now_ns, int64_t wall_ns) const {
    const int64_t taken = now_ns - s.received_ns;
    return cfg_.service.shared_clock ? std::max(taken, wall_ns - s.state_stamp_ns) : taken;
  }
  void checkHealth(int64_t now_ns, int64_t wall_ns);
  int64_t timeoutNs() const { return static_cast<int64_t>(cfg_.service.state_timeout * 1e9); }
  int64_t staleAfterNs() const { return static_cast<int64_t>(cfg_.service.stale_after * 1e9); }
  /// Not commanded by the plan: no fresh state, no state at all, or two writers claim it.
  static bool silent(const DroneSlot& s) {
    return s.stale || s.lost || s.duplicate || s.transit || s.bridge_silent || s.link_down ||
           s.bridge_waiting || s.bridge_duplicate;
  }
  void beginSilence(DroneSlot& s);
  void ack(uint32_t drone, uint64_t seq, bool accepted, const char* code, const char* text);
  void submitJournal();
  void update(double t, int64_t fleet_now_ns, int64_t now_ns);
  void publishCommand(DroneSlot& slot, const Vec4& u, uint8_t mode, int64_t stamp);
  static uint8_t silentMode(const DroneSlot& s) {
    if (s.duplicate) return fleetmpc_msg_MODE_HOLD_DUPLICATE;
    return s.lost ? fleetmpc_msg_MODE_LOST : fleetmpc_msg_MODE_HOVER_STALE;
  }
  void publishStatus(double t, const ControlOutput* out, int64_t stamp, int64_t now_ns);
  /// What the drone of slot i tracks: the carrot on its path, or where it holds until the path
  /// exists, or (no map planning) its target.
  Vec6 trackedTarget(DroneSlot& s, int i, double t);
  /// The plan check: brakes the members whose predicted points enter the keep-out minus the
  /// tolerance (mode brake, a plan_unsafe event when it begins).
  void checkPlans();

  FleetConfig cfg_;
  ManagerOptions opt_;
  int64_t last_fleet_now_ns_ = 0;  ///< fleet clock of the last update (lock-step: simulated time)
  DynamicFleet fleet_;
  FleetTopics dds_;
  BrakingPredictor predictor_;
  BrakingSafetyCheck braking_;
  Entity state_reader_, target_reader_, command_writer_, status_writer_, plan_writer_;
  Entity operator_reader_, health_reader_;
  Entity waitset_;
  dds_entity_t target_condition_ = 0;
  bool target_attached_ = true;
  int64_t period_ns_ = 0;
  std::vector<DroneSlot> slots_;
  // Reused every update (capacity reserved up front: no allocation in the loop).
  std::vector<int> member_specs_, member_slots_, stale_slots_, grounded_slots_;
  std::vector<Vec6> states_, obstacles_;
  std::vector<const DroneModel*> member_models_;
  std::vector<DroneModelPtr> spec_models_;  ///< per scenario drone, from the registry
  std::vector<Vec4> commands_;  ///< per member: what is sent (the plan, or the drone's hover)
  std::vector<uint8_t> modes_;  ///< per member
  std::vector<char> brake_;
  std::vector<const SilentDroneEnvelope*> silent_envelopes_;
  std::vector<double> solve_us_;
  std::array<fleetmpc_msg_DroneStatusEntry, kMaxDrones> status_entries_{};
  std::array<fleetmpc_msg_StatusEvent, kMaxEvents> events_{};
  uint32_t n_events_ = 0, dropped_events_ = 0;
  /// stderr: at most 5 lines a second per event code and drone, then one summary line (a flood
  /// of bad samples is not megabytes of log). FleetStatus keeps its own bound (kMaxEvents).
  LogLimiter log_limiter_{5, 1.0, "[serve] "};
  std::array<fleetmpc_msg_PlanPoint, kMaxPlanPoints> plan_points_{};
  std::vector<int64_t> reported_unknown_;
  std::array<QueuedAck, kMaxAcks> acks_{};
  std::array<fleetmpc_msg_TargetAck, kMaxAcks> ack_out_{};
  int n_acks_ = 0;
  std::unique_ptr<JournalWriter> journal_;     // null: no journal
  std::unique_ptr<JournalSnapshot> snapshot_;  // reused: no allocation per write
  uint64_t updates_ = 0, deadline_misses_ = 0, status_seq_ = 0, plan_seq_ = 0;
  uint64_t brake_commands_ = 0;  ///< commands replaced by the drone's hover (braking check)
  double max_start_late_ms_ = 0.0, max_update_ms_ = 0.0;  ///< real-time mode, see ManagerReport
  const ScenarioMap* map_ = nullptr;                      ///< cfg_.map
  std::unique_ptr<PathWorker> paths_;  ///< null: no map or map.planner.enabled false
  double lookahead_ = 0.0;
  uint64_t plan_unsafe_commands_ = 0, paths_planned_ = 0;
  int unsafe_run_ = 0;  ///< updates in a row with an unsafe plan
  double max_plan_s_ = 0.0;
  uint64_t drone_replans_ = 0;  ///< tries round parked or silent drones
  uint64_t yields_ = 0;         ///< waits off another drone's way (right of way)
  // Reused by trackedTarget and checkPlans (reserved: no allocation in the loop).
  std::vector<NearbyDrone> nearby_;
  std::vector<PathBlocker> blockers_;
  std::unique_ptr<PlanChecker> plan_checker_;  ///< with a map: the plan check (fleet/plan_check)
  std::vector<char> unsafe_;
};

void FleetManager::createEndpoints() {
  const dds_entity_t p = dds_.participant;
  // Secured: every drone publishes in a partition of its own (README "Security"), read by a reader
  // of its own: a sample is taken for the drone whose partition it came in, and only for it.
  if (!dds_.secured) state_reader_ = makeStateEndpoint(p, dds_.state, Role::kReader);
  target_reader_ = makeTargetEndpoint(p, dds_.target, Role::kReader);
  operator_reader_ = makeOperatorEndpoint(p, dds_.operator_command, Role::kReader);
  // Secured: the bridges' health comes in each drone's partition, as its states (below); a
  // grant without the health topic leaves no topic (a fleet without bridges).
  if (!dds_.secured && dds_.health.get() > 0)
    health_reader_ = makeHealthEndpoint(p, dds_.health, Role::kReader);
  QosOptions cmd_qos;
  cmd_qos.deadline_s = 2.0 * cfg_.controlPeriod();
  // The commands of one update go out together (dds_write_flush after the last; the first one
  // leaves at once with the writer's heartbeat): ~40 us less for the last drone at 10 drones,
  // and fewer wake-ups of the receiver (README, latency; test ServiceBatching).
  cmd_qos.batch = true;
  command_writer_ = makeCommandEndpoint(p, dds_.command, Role::kWriter, cmd_qos);
  status_writer_ = makeStatusEndpoint(p, dds_.status, Role::kWriter);
  plan_writer_ = makePlanEndpoint(p, dds_.plan, Role::kWriter);
  waitset_ = Entity(ddsCheck(dds_create_waitset(p), "create waitset"));
  auto attach = [&](dds_entity_t reader) {
    const dds_entity_t rc =
        ddsCheck(dds_create_readcondition(reader, DDS_ANY_STATE), "read condition");
    ddsCheck(dds_waitset_attach(waitset_, rc, reader), "waitset attach");
    return rc;
  };
  if (!dds_.secured) attach(state_reader_);
  target_condition_ = attach(target_reader_);
  attach(operator_reader_);
  if (health_reader_.get() > 0) attach(health_reader_);
  const Ros2Settings& ros = cfg_.service.ros2;
  for (DroneSlot& s : slots_) {
    if (dds_.secured) {
      QosOptions own;
      own.partition = droneStatePartition(s.id);
      s.state_reader = makeStateEndpoint(p, dds_.state, Role::kReader, own);
      attach(s.state_reader);
      if (dds_.health.get() > 0) {
        s.health_reader = makeHealthEndpoint(p, dds_.health, Role::kReader, own);
        attach(s.health_reader);
      }
    }
    if (ros.pose_input) {
      const std::string name = ros2PoseTopic(ros.prefix, s.id);
      const dds_entity_t t = ddsCheck(dds_create_topic(p, &geometry_msgs_msg_dds__PoseStamped__desc,
                                                       name.c_str(), nullptr, nullptr),
                                      ("create topic " + name).c_str());
      s.pose_reader = makeRosPoseEndpoint(p, t, Role::kReader);
      attach(s.pose_reader);
    }
    if (ros.cmd_vel) {
      const std::string name = ros2CmdVelTopic(ros.prefix, s.id);
      const dds_entity_t t = ddsCheck(
          dds_create_topic(p, &geometry_msgs_msg_dds__Twist__desc, name.c_str(), nullptr, nullptr),
          ("create topic " + name).c_str());
      s.cmd_vel_writer = makeRosCmdVelEndpoint(p, t, Role::kWriter);
    }
  }
}

void FleetManager::event(int64_t drone, const char* code, const char* text) {
  if (!opt_.quiet && log_limiter_.allow(code, drone, monotonicNs() * 1e-9)) {
    if (drone >= 0) {
      std::fprintf(stderr, "[serve] drone %lld: %s: %s\n", static_cast<long long>(drone), code,
                   text);
    } else {
      std::fprintf(stderr, "[serve] %s: %s\n", code, text);
    }
  }
  if (n_events_ == kMaxEvents) {
    ++dropped_events_;
    return;
  }
  fleetmpc_msg_StatusEvent& e = events_[n_events_++];
  e.drone_id = drone;
  copyText(e.code, code);
  copyText(e.text, text);
}

void FleetManager::acceptState(DroneSlot& slot, const fleetmpc_msg_DroneState& s, uint64_t writer) {
  char why[96];
  if (!validState(s, cfg_.service.limits, why, sizeof why)) {
    ++slot.rejected;
    event(slot.id, "state_rejected", why);
    return;
  }
  // On a shared clock a stamp from the future is a clock fault: its age would read as fresh.
  constexpr int64_t kFutureSlackNs = 50'000'000;
  if (cfg_.service.shared_clock && !opt_.lockstep && s.stamp_ns > wallNs() + kFutureSlackNs) {
    ++slot.rejected;
    std::snprintf(why, sizeof why, "stamp %.3f s in the future (service.shared_clock is true)",
                  (s.stamp_ns - wallNs()) * 1e-9);
    event(slot.id, "state_rejected", why);
    return;
  }
  const int64_t now = monotonicNs();
  if (!slot.has_owner || writer == slot.owner) {
    slot.has_owner = true;
    slot.owner = writer;
    slot.owner_heard_ns = now;
  } else if (!slot.duplicate && (!slot.alive || now - slot.owner_heard_ns > timeoutNs())) {
    // The old writer is gone (a restarted simulator or bridge): the new one speaks for the drone,
    // its sequence numbers start anew (the filter is per writer).
    slot.owner = writer;
    slot.owner_heard_ns = now;
    event(slot.id, "writer_changed", "a new state writer took over from one that is gone");
  } else {
    ++slot.intruder_samples;
    slot.intruder = writer;
    slot.intruder_heard_ns = now;
    if (!slot.duplicate) {
      slot.duplicate = true;
      event(slot.id, "duplicate_writer",
            "a second writer publishes this drone's state: hover until one is gone");
    }
    return;  // an intruder's sample is never flown on
  }
  // Replays and samples that waited too long are not flown on either (their age is the stamp's).
  if (cfg_.service.shared_clock && !opt_.lockstep &&
      (s.stamp_ns < slot.state_stamp_ns || wallNs() - s.stamp_ns > staleAfterNs())) {
    ++slot.rejected;
    std::snprintf(why, sizeof why, "stamp %.3f s old%s", (wallNs() - s.stamp_ns) * 1e-9,
                  s.stamp_ns < slot.state_stamp_ns ? ", older than the last state" : "");
    event(slot.id, "state_rejected", why);
    return;
  }
  if (slot.state_filter.check(s.seq, writer) == SequenceFilter::Verdict::kOld) return;
  slot.state << s.x, s.y, s.z, wrapAngle(s.psi), s.vx, s.vy;
  slot.state_seq = s.seq;
  slot.state_stamp_ns = s.stamp_ns;
  slot.received_ns = now;
  slot.fresh = true;
  slot.alive = true;
  if (!slot.joined) {
    slot.joined = true;
    slot.stale = false;
    slot.lost = false;
    slot.has_envelope = false;
    // Until a target arrives the drone holds where it joined.
    if (!slot.has_target) {
      slot.target << slot.state.head<4>(), 0.0, 0.0;
      slot.has_target = true;
    }
    std::snprintf(why, sizeof why, "joined at (%.2f, %.2f, %.2f)", s.x, s.y, s.z);
    event(slot.id, "join", why);
  }
  // Outside the walls (not shrunk by the margin) the drone stays controlled (its wall term pulls
  // it back); one event when it leaves the box and one when it is back, not one per sample.
  // Leaving counts from kArenaEventToleranceM beyond the walls: a drone on the floor sits at
  // z ~ -1 mm under mocap noise and would otherwise flap between the two events.
  const Vec3 p = slot.state.head<3>();
  const bool inside = insideArena(cfg_.scenario.arena, p, 0.0, why, sizeof why);
  char unused[8];
  if (!slot.outside_arena &&
      !insideArena(cfg_.scenario.arena, p, -kArenaEventToleranceM, unused, sizeof unused)) {
    slot.outside_arena = true;
    event(slot.id, "outside_arena", why);
  } else if (slot.outside_arena && inside) {
    slot.outside_arena = false;
    event(slot.id, "inside_arena", "back inside the arena");
  }
}

void FleetManager::takeStates() {
  if (!dds_.secured) return takeStates(state_reader_, nullptr);
  for (DroneSlot& s : slots_) takeStates(s.state_reader, &s);
}

void FleetManager::takeStates(dds_entity_t reader, DroneSlot* own) {
  void* samples[kTakeBatch] = {nullptr};
  dds_sample_info_t infos[kTakeBatch];
  for (;;) {
    const int n = dds_take(reader, samples, infos, kTakeBatch, kTakeBatch);
    if (n <= 0) break;
    for (int i = 0; i < n; ++i) {
      const auto* s = static_cast<const fleetmpc_msg_DroneState*>(samples[i]);
      fleetmpc_msg_DroneState key{};
      if (!infos[i].valid_data) {
        // Disposed or no live writer (liveliness lost): the drone leaves at the next check.
        if (dds_instance_get_key(reader, infos[i].instance_handle, &key) != DDS_RETCODE_OK)
          continue;
        s = &key;
      }
      DroneSlot* slot = slotById(s->drone_id);
      if (own && slot != own) {  // drone d's writer speaking for another drone: never taken
        ++own->rejected;
        if (!own->reported_foreign_state) {
          own->reported_foreign_state = true;  // once: not the hot path
          event(own->id, "state_rejected",
                "a state naming another drone in this drone's partition (ignored)");
        }
        continue;
      }
      if (!slot) {
        if (std::find(reported_unknown_.begin(), reported_unknown_.end(), s->drone_id) ==
            reported_unknown_.end()) {
          reported_unknown_.push_back(s->drone_id);  // once per id: not the hot path
          event(s->drone_id, "unknown_drone", "state for a drone not in the fleet configuration");
        }
        continue;
      }
      if (!infos[i].valid_data) {
        if (infos[i].instance_state != DDS_IST_ALIVE) slot->alive = false;
        continue;
      }
      acceptState(*slot, *s, infos[i].publication_handle);
      // A writer that disposed (or lost liveliness) right after its last sample hands that
      // sample over valid but with the instance no longer alive: the drone leaves all the same.
      if (infos[i].instance_state != DDS_IST_ALIVE) slot->alive = false;
    }
    dds_return_loan(reader, samples, n);
    if (n < kTakeBatch) break;
  }
}

void FleetManager::takePoses(DroneSlot& slot) {
  void* samples[8] = {nullptr};
  dds_sample_info_t infos[8];
  const int n = dds_take(slot.pose_reader, samples, infos, 8, 8);
  for (int i = 0; i < n; ++i) {
    if (!infos[i].valid_data) continue;
    const auto& ps = *static_cast<const geometry_msgs_msg_dds__PoseStamped_*>(samples[i]);
    const auto& q = ps.pose.orientation;
    fleetmpc_msg_DroneState s{};
    s.drone_id = static_cast<uint32_t>(slot.id);
    s.seq = ++slot.pose_seq;
    s.stamp_ns = static_cast<int64_t>(ps.header.stamp.sec) * 1000000000LL + ps.header.stamp.nanosec;
    // An unstamped pose (stamp 0, as some drivers send) takes the writer's source timestamp, so
    // that successive poses still give a velocity.
    if (s.stamp_ns == 0) s.stamp_ns = infos[i].source_timestamp;
    s.x = ps.pose.position.x;
    s.y = ps.pose.position.y;
    s.z = ps.pose.position.z;
    // Yaw of the quaternion, also when it is not normalised; a zero or non-finite one carries no
    // orientation: psi NaN, so the sample is rejected (and reported) like any non-finite state.
    const double qn2 = q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z;
    s.psi = std::isfinite(qn2) && qn2 > 0.25
                ? std::atan2(2.0 * (q.w * q.z + q.x * q.y),
                             q.w * q.w + q.x * q.x - q.y * q.y - q.z * q.z)
                : std::numeric_limits<double>::quiet_NaN();
    // A pose has no velocity: difference successive poses of one writer, rotate into the
    // vehicle frame.
    const uint64_t writer = infos[i].publication_handle;
    const Vec3 pos(s.x, s.y, s.z);
    const double dt = (s.stamp_ns - slot.pose_stamp_ns) * 1e-9;
    if (slot.has_pose && writer == slot.pose_writer && dt > 1e-4 && dt < 0.5) {
      const Vec3 vw = (pos - slot.pose_pos) / dt;
      const double c = std::cos(s.psi), sn = std::sin(s.psi);
      s.vx = c * vw[0] + sn * vw[1];
      s.vy = -sn * vw[0] + c * vw[1];
    }
    slot.has_pose = true;
    slot.pose_writer = writer;
    slot.pose_stamp_ns = s.stamp_ns;
    slot.pose_pos = pos;
    // The writer tells two pose sources for one drone apart (two mocap bodies mapped to one id,
    // a second driver): duplicate_writer and hover, as for DroneState writers.
    acceptState(slot, s, writer);
  }
  if (n > 0) dds_return_loan(slot.pose_reader, samples, n);
}

void FleetManager::ack(uint32_t drone, uint64_t seq, bool accepted, const char* code,
                       const char* text) {
  QueuedAck& q = acks_[n_acks_++];  // takeTargets takes no more samples than there are free acks
  q.ack.drone_id = drone;
  q.ack.seq = seq;
  q.ack.accepted = accepted;
  copyText(q.ack.code, code);
  copyText(q.ack.text, text);
  q.gen = accepted && journal_ ? kAckAwaitsSubmit : 0;
}

void FleetManager::takeTargets() {
  void* samples[kTakeBatch] = {nullptr};
  dds_sample_info_t infos[kTakeBatch];
  bool accepted_any = false;
  // Every sample taken gets one ack in the status; the rest waits in the reader for the next
  // update when the acks of this one are all used.
  while (n_acks_ < kMaxAcks) {
    const int budget = std::min(kTakeBatch, kMaxAcks - n_acks_);
    const int n = dds_take(target_reader_, samples, infos, budget, budget);
    if (n <= 0) break;
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;  // a client that exits leaves its target in force
      const auto& s = *static_cast<const fleetmpc_msg_DroneTarget*>(samples[i]);
      char why[96];
      DroneSlot* slot = slotById(s.drone_id);
      if (!slot) {
        std::snprintf(why, sizeof why, "target (%.2f, %.2f, %.2f) for a drone not in the fleet",
                      s.x, s.y, s.z);
        event(s.drone_id, "unknown_drone", why);
        ack(s.drone_id, s.seq, false, "unknown_drone", why);
        continue;
      }
      if (!validTarget(s, cfg_.service.limits, why, sizeof why)) {
        ++slot->rejected;
        event(slot->id, "target_rejected", why);
        ack(s.drone_id, s.seq, false, "invalid", why);
        continue;
      }
      // Targets lie inside the (effective) arena shrunk by its margin; the previous one is kept.
      const ArenaSettings& arena = cfg_.scenario.arena;
      if (!insideArena(arena, Vec3(s.x, s.y, s.z), arena.margin, why, sizeof why)) {
        ++slot->rejected;
        event(slot->id, "target_rejected", why);
        ack(s.drone_id, s.seq, false, "arena", why);
        continue;
      }
      // In a map: free, outside the keep-out and connected to the drone through free space;
      // else refused with the nearest free point (the previous target is kept).
      if (map_) {
        const Vec3 p(s.x, s.y, s.z);
        const Vec3 from = slot->joined
                              ? Vec3(slot->state.head<3>())
                              : Vec3(cfg_.scenario.drones[slot->spec].initial_state.head<3>());
        const PointCheck c = map_->planner->checkPoint(p, &from);
        if (!c.ok()) {
          ++slot->rejected;
          const char* fault = c.fault == PointFault::kOccupied        ? "occupied"
                              : c.fault == PointFault::kKeepOut       ? "in the keep-out"
                              : c.fault == PointFault::kOutsideVolume ? "outside the volume"
                              : c.fault == PointFault::kTooNearToHold ? "too near to hold"
                                                                      : "not connected";
          if (c.has_nearest) {
            std::snprintf(why, sizeof why,
                          "(%.2f, %.2f, %.2f) %s; nearest free (%.2f, %.2f, %.2f) %.2f m", p.x(),
                          p.y(), p.z(), fault, c.nearest_free.x(), c.nearest_free.y(),
                          c.nearest_free.z(), c.nearest_distance);
          } else {
            std::snprintf(why, sizeof why, "(%.2f, %.2f, %.2f) %s; no free point", p.x(), p.y(),
                          p.z(), fault);
          }
          event(slot->id, "target_rejected", why);
          char short_why[72];
          if (c.has_nearest) {
            std::snprintf(short_why, sizeof short_why, "%s; nearest free (%.2f, %.2f, %.2f) %.2f m",
                          fault, c.nearest_free.x(), c.nearest_free.y(), c.nearest_free.z(),
                          c.nearest_distance);
          } else {
            std::snprintf(short_why, sizeof short_why, "%s; no free point", fault);
          }
          ack(s.drone_id, s.seq, false, "map", short_why);
          continue;
        }
      }
      if (slot->target_filter.check(s.seq, infos[i].publication_handle) ==
          SequenceFilter::Verdict::kOld) {
        ack(s.drone_id, s.seq, false, "old_seq",
            "sequence number not above the last one of this writer");
        continue;
      }
      // A start a day or more away from the fleet clock was scheduled on another clock (a
      // real-time mission for a lock-step manager, or --t0 0 for a real-time one): it would
      // never fall due, or every step would at once. Refused and reported, never silently lost.
      const int64_t clock_ns = opt_.lockstep ? last_fleet_now_ns_ : wallNs();
      constexpr int64_t kDayNs = 86400LL * 1000000000LL;
      if (s.start_ns != 0 && (s.start_ns > clock_ns + kDayNs || s.start_ns < clock_ns - kDayNs)) {
        ++slot->rejected;
        std::snprintf(why, sizeof why, "start %.0f s from the fleet clock (%s)",
                      (s.start_ns - clock_ns) * 1e-9,
                      opt_.lockstep ? "lock-step: mission --t0 0" : "real time: no --t0");
        event(slot->id, "target_rejected", why);
        ack(s.drone_id, s.seq, false, "clock", why);
        continue;
      }
      // A target cancels whatever was scheduled from its start on (start 0: now).
      const int64_t start = s.start_ns;
      int keep = 0;
      while (keep < slot->n_pending && slot->pending[keep].start_ns < start) ++keep;
      slot->n_pending = keep;
      if (slot->n_pending == kMaxMissionSteps) {
        event(slot->id, "target_rejected", "too many scheduled targets");
        ack(s.drone_id, s.seq, false, "too_many", "too many scheduled targets");
        accepted_any = true;  // the cancelled steps change the journal all the same
        continue;
      }
      PendingTarget& p = slot->pending[slot->n_pending++];
      p.start_ns = start;
      p.state << s.x, s.y, s.z, s.psi, s.vx, s.vy;
      ack(s.drone_id, s.seq, true, "accepted", journal_ ? "journaled" : "not journaled");
      accepted_any = true;
    }
    dds_return_loan(target_reader_, samples, n);
    if (n < budget) break;
  }
  if (accepted_any && journal_) submitJournal();
}

// Hands the journaled state (client targets and scheduled steps) to the writer thread; the acks
// of the samples just accepted wait for that write.
void FleetManager::submitJournal() {
  JournalSnapshot& snap = *snapshot_;
  snap.n = 0;
  for (const DroneSlot& s : slots_) {
    if (!s.target_from_client && s.n_pending == 0) continue;
    JournalSnapshot::Drone& d = snap.drones[snap.n++];
    d.id = s.id;
    d.has_target = s.target_from_client;
    d.target = s.target;
    d.n_pending = s.n_pending;
    for (int k = 0; k < s.n_pending; ++k)
      d.pending[k] = {s.pending[k].start_ns, s.pending[k].state};
  }
  const uint64_t gen = journal_->submit(snap);
  for (int i = 0; i < n_acks_; ++i) {
    if (acks_[i].gen == kAckAwaitsSubmit) acks_[i].gen = gen;
  }
}

void FleetManager::beginSilence(DroneSlot& s) {
  // It may still fly the last tracking command it received: the manager sent commands from its
  // last state until the first update that found it stale (stale_after + one period), and the
  // drone holds the last one for its watchdog; then it hovers by itself.
  const FailsafeSettings& f = cfg_.scenario.failsafe;
  const DroneModel& model = *spec_models_[s.spec];
  const bool tracking = s.last_mode == fleetmpc_msg_MODE_TRACKING;
  const Vec4 u = tracking ? s.last_cmd : hoverInput(model, s.state, f.hover_time_constant);
  const double hold =
      tracking ? cfg_.service.stale_after + cfg_.controlPeriod() + f.command_hold : 0.0;
  s.envelope.compute(predictor_, model, s.state, u, hold);
  s.has_envelope = true;
}

void FleetManager::checkHealth(int64_t now_ns, int64_t wall_ns) {
  const auto timeout = static_cast<int64_t>(cfg_.service.state_timeout * 1e9);
  const auto stale_after = static_cast<int64_t>(cfg_.service.stale_after * 1e9);
  char text[96];
  for (DroneSlot& s : slots_) {
    if (!s.joined) continue;
    const int64_t age = stateAgeNs(s, now_ns, wall_ns);
    // In lock-step the simulator waits for the manager: wall-clock age means nothing there.
    const bool gone = !s.alive || (!opt_.lockstep && age > timeout);
    const bool stale = !opt_.lockstep && age > stale_after;
    if (gone != s.lost) {
      s.lost = gone;
      if (gone) {
        std::snprintf(text, sizeof text, "%s: hover, still an obstacle (fleetmpc remove)",
                      !s.alive ? "state writer gone" : "state timeout");
      } else {
        std::snprintf(text, sizeof text, "heard again (state age %.3f s)", age * 1e-9);
      }
      event(s.id, gone ? "lost" : "found", text);
    }
    if (stale != s.stale) {
      s.stale = stale;
      if (stale) {
        std::snprintf(text, sizeof text, "state %.3f s old: hover, obstacle for the others",
                      age * 1e-9);
      } else {
        std::snprintf(text, sizeof text, "state fresh again (%.3f s)", age * 1e-9);
      }
      event(s.id, stale ? "stale" : "fresh", text);
    }
    // Two writers: resolved when one of them has been silent for state_timeout. If it is the
    // first, it is gone (a drone restarted before its old writer's lease ran out): the second one
    // speaks for the drone from now on.
    if (s.duplicate && now_ns - s.intruder_heard_ns > timeout) {
      s.duplicate = false;
      std::snprintf(text, sizeof text, "the second writer is silent (%u samples ignored)",
                    s.intruder_samples);
      event(s.id, "duplicate_resolved", text);
    } else if (s.duplicate && now_ns - s.owner_heard_ns > timeout) {
      s.duplicate = false;
      s.owner = s.intruder;
      s.owner_heard_ns = s.intruder_heard_ns;
      event(s.id, "writer_changed", "the first writer is silent: the second one speaks for it");
    }
    const bool waiting = !s.has_health && cfg_.service.bridged(s.id);
    if (waiting != s.bridge_waiting) {
      event(s.id, waiting ? "bridge_waiting" : "bridge_heard",
            waiting ? "no health from its bridge yet (service.bridged_drones): hover, an obstacle"
                    : "its bridge reports for the first time");
      s.bridge_waiting = waiting;
    }
    const bool two_bridges = s.health_intruder != 0 && now_ns - s.health_intruder_ns <= timeout;
    if (two_bridges != s.bridge_duplicate) {
      event(s.id, two_bridges ? "bridge_duplicate" : "bridge_unique",
            two_bridges
                ? "a second bridge reports this drone: hover, an obstacle, until one is gone"
                : "one bridge reports this drone again");
      s.bridge_duplicate = two_bridges;
    }
    // A bridge the configuration does not list: after a manager restart its drone would be
    // planned from its states alone until the bridge is heard again.
    if (s.has_health && !cfg_.service.bridged(s.id) && !s.reported_unlisted) {
      event(s.id, "bridge_unlisted",
            "its bridge reports but service.bridged_drones does not list it (driver guide)");
      s.reported_unlisted = true;
    }
    if (s.has_health) {
      const uint8_t f = s.health_flying;
      const bool grounded = f == fleetmpc_msg_FLYING_LANDED || f == fleetmpc_msg_FLYING_EMERGENCY;
      const bool transit = f == fleetmpc_msg_FLYING_TAKING_OFF || f == fleetmpc_msg_FLYING_LANDING;
      const bool bridge_silent = now_ns - s.health_ns > timeout;
      if (grounded != s.grounded) {
        event(s.id, grounded ? "grounded" : "airborne",
              grounded ? (f == fleetmpc_msg_FLYING_EMERGENCY
                              ? "its bridge reports emergency: out of the plan, no obstacle"
                              : "its bridge reports it landed: out of the plan, no obstacle")
                       : "its bridge reports it airborne: back in the plan");
        // Airborne without a client's target: hold where it is now, not where it joined on the
        // floor.
        if (!grounded && !s.target_from_client) s.target << s.state.head<4>(), 0.0, 0.0;
        s.grounded = grounded;
      }
      if (transit != s.transit) {
        event(s.id, transit ? "transit" : "transit_done",
              transit ? "taking off or landing: hover, an obstacle for the others"
                      : "take-off or landing over");
        s.transit = transit;
      }
      if (bridge_silent != s.bridge_silent) {
        std::snprintf(text, sizeof text, "%s",
                      bridge_silent
                          ? "no health from its bridge for state_timeout: hover, an obstacle"
                          : "its bridge reports again");
        event(s.id, bridge_silent ? "bridge_silent" : "bridge_heard", text);
        s.bridge_silent = bridge_silent;
      }
      // Judged on the last sample even when the bridge is silent: its link was down then, and
      // bridge_silent covers the rest.
      const bool link_down = s.health_link != fleetmpc_msg_LINK_OK;
      if (link_down != s.link_down) {
        if (link_down) {
          std::snprintf(text, sizeof text,
                        "its bridge has no telemetry link (%s, telemetry age %.3f s): hover, an "
                        "obstacle",
                        s.health_link == fleetmpc_msg_LINK_LOST ? "lost" : "waiting",
                        s.health_telemetry_age_s);
        } else {
          std::snprintf(text, sizeof text, "its bridge hears the drone again: back in the plan");
        }
        event(s.id, link_down ? "bridge_link_down" : "bridge_link_ok", text);
        s.link_down = link_down;
      }
    }
    if (s.grounded) {
      s.has_envelope = false;
      continue;
    }
    if (silent(s) && !s.has_envelope) beginSilence(s);
    if (!silent(s)) s.has_envelope = false;
  }
}

void FleetManager::takeHealth(int64_t now_ns) {
  if (!dds_.secured) return takeHealth(health_reader_, nullptr, now_ns);
  for (DroneSlot& s : slots_) takeHealth(s.health_reader, &s, now_ns);
}

void FleetManager::takeHealth(dds_entity_t reader, DroneSlot* own, int64_t now_ns) {
  if (reader <= 0) return;
  void* samples[kTakeBatch] = {nullptr};
  dds_sample_info_t infos[kTakeBatch];
  for (;;) {
    const int n = dds_take(reader, samples, infos, kTakeBatch, kTakeBatch);
    if (n <= 0) break;
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto& h = *static_cast<const fleetmpc_msg_DroneHealth*>(samples[i]);
      if (h.source != fleetmpc_msg_HEALTH_SOURCE_BRIDGE) continue;  // mocap: events only
      DroneSlot* slot = slotById(h.drone_id);
      // Secured: only the health of the partition's own drone (a drone's identity may write in
      // its partition only, so another drone's bridge cannot ground this one).
      if (own && slot != own) {
        if (!own->reported_foreign_health) {
          char text[96];
          std::snprintf(text, sizeof text, "a health sample in its partition names drone %u",
                        h.drone_id);
          event(own->id, "health_rejected", text);
          own->reported_foreign_health = true;
        }
        continue;
      }
      if (!slot) continue;
      const uint64_t writer = infos[i].publication_handle;
      if (!slot->has_health || writer == slot->health_owner ||
          now_ns - slot->health_owner_ns > timeoutNs()) {
        if (writer != slot->health_owner) slot->health_intruder = 0;  // a new owner
        slot->health_owner = writer;
        slot->health_owner_ns = now_ns;
      } else {
        slot->health_intruder = writer;
        slot->health_intruder_ns = now_ns;
        continue;
      }
      slot->has_health = true;
      slot->health_flying = h.flying;
      slot->health_link = h.link;
      slot->health_telemetry_age_s = h.telemetry_age_s;
      slot->health_ns = now_ns;
    }
    dds_return_loan(reader, samples, n);
    if (n < kTakeBatch) break;
  }
}

void FleetManager::takeOperatorCommands() {
  void* samples[kTakeBatch] = {nullptr};
  dds_sample_info_t infos[kTakeBatch];
  const int n = dds_take(operator_reader_, samples, infos, kTakeBatch, kTakeBatch);
  char text[96];
  for (int i = 0; i < n; ++i) {
    if (!infos[i].valid_data) continue;
    const auto& c = *static_cast<const fleetmpc_msg_OperatorCommand*>(samples[i]);
    DroneSlot* slot = slotById(c.drone_id);
    if (c.action != fleetmpc_msg_OPERATOR_REMOVE) {
      std::snprintf(text, sizeof text, "unknown operator action %u", c.action);
      event(c.drone_id, "remove_refused", text);
    } else if (!slot || !slot->joined) {
      event(c.drone_id, "remove_refused", "not in the fleet now");
    } else if (!slot->stale && !slot->lost) {
      // A drone whose states arrive is there, whatever its bridge says (dead, two of them, link
      // down): removed, it would leave the plan until its next state, an update without it as
      // an obstacle. Only a drone nobody hears can be down or gone.
      std::snprintf(text, sizeof text, "its states arrive (age %.3f s): not removed",
                    stateAgeNs(*slot, monotonicNs(), wallNs()) * 1e-9);
      event(c.drone_id, "remove_refused", text);
    } else {
      slot->joined = false;
      slot->stale = slot->lost = slot->has_envelope = slot->duplicate = false;
      // What its bridge said is kept (a rejoining drone whose bridge died is silent again), but
      // the flags derived from it are cleared so that a rejoin reports them again.
      slot->grounded = slot->transit = slot->bridge_silent = slot->link_down = false;
      slot->bridge_waiting = slot->bridge_duplicate = false;
      slot->has_owner = false;
      slot->fresh = false;
      // Back somewhere else, it starts its path anew (not from the old progress or a wait).
      slot->has_planned_goal = false;
      slot->tracker.clear();
      slot->stall.newTarget();
      event(c.drone_id, "removed", "removed by the operator: no longer an obstacle");
    }
  }
  if (n > 0) dds_return_loan(operator_reader_, samples, n);
}

void FleetManager::publishCommand(DroneSlot& slot, const Vec4& u, uint8_t mode, int64_t stamp) {
  fleetmpc_msg_VelocityCommand c{};
  c.drone_id = static_cast<uint32_t>(slot.id);
  c.seq = ++slot.cmd_seq;
  c.stamp_ns = stamp;
  c.state_seq = slot.state_seq;
  c.u_f = u[0];
  c.u_s = u[1];
  c.u_z = u[2];
  c.u_psi = u[3];
  c.mode = mode;
  slot.last_cmd = u;
  slot.last_mode = mode;
  dds_write(command_writer_, &c);
  if (slot.cmd_vel_writer.get() > 0) {
    // A ROS driver knows no modes: an all-zero Twist is its hover (ardrone_autonomy sends the
    // AR.Drone's hover flag for it), so every mode but tracking is sent as zero.
    const Vec4 v = mode == fleetmpc_msg_MODE_TRACKING
                       ? cmdVelValues(u, cfg_.scenario.drones[slot.spec].model.velocity(),
                                      cfg_.service.ros2.cmd_vel_si)
                       : Vec4::Zero();
    geometry_msgs_msg_dds__Twist_ tw{};
    tw.linear.x = v[0];
    tw.linear.y = v[1];
    tw.linear.z = v[2];
    tw.angular.z = v[3];
    dds_write(slot.cmd_vel_writer, &tw);
  }
}

void FleetManager::update(double t, int64_t fleet_now_ns, int64_t now_ns) {
  last_fleet_now_ns_ = fleet_now_ns;
  member_specs_.clear();
  stale_slots_.clear();
  grounded_slots_.clear();
  for (std::size_t i = 0; i < slots_.size(); ++i) {
    DroneSlot& s = slots_[i];
    if (!s.joined) continue;
    // Scheduled targets that are due replace the current one.
    int due = 0;
    while (due < s.n_pending && s.pending[due].start_ns <= fleet_now_ns + kTargetStartSlackNs)
      ++due;
    if (due > 0) {
      s.target = s.pending[due - 1].state;
      s.has_target = true;
      s.target_from_client = true;
      std::move(s.pending.begin() + due, s.pending.begin() + s.n_pending, s.pending.begin());
      s.n_pending -= due;
    }
    if (s.grounded) {
      grounded_slots_.push_back(static_cast<int>(i));
    } else if (silent(s)) {
      stale_slots_.push_back(static_cast<int>(i));
    } else {
      member_specs_.push_back(s.spec);
    }
  }
  const int rebuilds = fleet_.rebuilds();
  constexpr int kChain = SilentDroneEnvelope::kChainPoints;
  if (fleet_.setMembers(member_specs_, kChain * static_cast<int>(stale_slots_.size()))) {
    char text[96];
    std::snprintf(text, sizeof text, "%zu drones in the OCP, %zu stale (%s)", member_specs_.size(),
                  stale_slots_.size(), fleet_.rebuilds() != rebuilds ? "rebuilt" : "in place");
    event(-1, "resize", text);
  }
  // The controller's order (kept drones first, then those that joined); slot i has spec i.
  member_slots_.assign(fleet_.members().begin(), fleet_.members().end());
  const ControlOutput* out = nullptr;
  if (!fleet_.empty()) {
    states_.resize(member_slots_.size());
    for (std::size_t m = 0; m < member_slots_.size(); ++m) {
      DroneSlot& s = slots_[member_slots_[m]];
      states_[m] = s.state;
      fleet_.setTarget(static_cast<int>(m), trackedTarget(s, member_slots_[m], t));
    }
    obstacles_.clear();
    for (const ObstacleSpec& o : cfg_.scenario.obstacles) {
      Vec6 ob;
      ob << o.position + t * o.velocity, o.velocity;  // constant velocity from t = 0, as `run`
      obstacles_.push_back(ob);
    }
    // A silent drone is a chain of static obstacles over its braking envelope.
    silent_envelopes_.clear();
    for (int i : stale_slots_) {
      silent_envelopes_.push_back(&slots_[i].envelope);
      for (const Vec3& p : slots_[i].envelope.chain) {
        Vec6 ob;
        ob << p, Vec3::Zero();
        obstacles_.push_back(ob);
      }
    }
    if (opt_.before_update) opt_.before_update(updates_, fleet_.mutableController());
    out = &fleet_.update(t, states_, obstacles_);
    if (solve_us_.size() < solve_us_.capacity()) solve_us_.push_back(out->info.solve_time_us);
    if (out->hover_failsafe) event(-1, "hover_failsafe", toString(out->info.status));
    commands_.assign(out->commands.begin(), out->commands.end());
    modes_.assign(member_slots_.size(), out->hover_failsafe ? fleetmpc_msg_MODE_HOVER_FAILSAFE
                                                            : fleetmpc_msg_MODE_TRACKING);
    if (map_ && !out->hover_failsafe) checkPlans();
    if (!out->hover_failsafe && cfg_.scenario.failsafe.braking_check) {
      member_models_.clear();
      for (int i : member_slots_) member_models_.push_back(spec_models_[i].get());
      const int braked =
          braking_.apply(member_models_, states_, &commands_, &brake_, silent_envelopes_.data(),
                         static_cast<int>(silent_envelopes_.size()));
      if (braked > 0) {
        for (std::size_t m = 0; m < member_slots_.size(); ++m) {
          if (brake_[m]) modes_[m] = fleetmpc_msg_MODE_BRAKE;
        }
        brake_commands_ += static_cast<uint64_t>(braked);
      }
    }
  }
  const int64_t stamp = opt_.lockstep ? fleet_now_ns : wallNs();
  for (std::size_t m = 0; m < member_slots_.size(); ++m)
    publishCommand(slots_[member_slots_[m]], commands_[m], modes_[m], stamp);
  for (int i : stale_slots_) publishCommand(slots_[i], Vec4::Zero(), silentMode(slots_[i]), stamp);
  for (int i : grounded_slots_)
    publishCommand(slots_[i], Vec4::Zero(), fleetmpc_msg_MODE_GROUNDED, stamp);
  dds_write_flush(command_writer_);  // the writer batches: this sends the update's commands
  ++updates_;
  publishStatus(t, out, stamp, now_ns);
  for (DroneSlot& s : slots_) s.fresh = false;
}

void FleetManager::publishStatus(double t, const ControlOutput* out, int64_t stamp,
                                 int64_t now_ns) {
  fleetmpc_msg_FleetStatus st{};
  st.manager_id = static_cast<uint32_t>(cfg_.service.manager_id);
  st.seq = ++status_seq_;
  st.stamp_ns = stamp;
  st.t = t;
  st.solve_us = out ? out->info.solve_time_us : 0.0;
  st.residual = out ? out->info.residual : 0.0;
  copyText(st.solve_status, out ? toString(out->info.status) : "no_drones");
  st.solve_iterations = out ? static_cast<uint32_t>(out->info.iterations) : 0;
  st.deadline_misses = deadline_misses_;
  st.updates = updates_;
  uint32_t n = 0;
  const int64_t wall_now = wallNs();
  auto entry = [&](const DroneSlot& s, uint8_t mode, const Vec4& u) {
    fleetmpc_msg_DroneStatusEntry& e = status_entries_[n++];
    e.drone_id = static_cast<uint32_t>(s.id);
    e.mode = mode;
    e.state_seq = s.state_seq;
    for (int k = 0; k < 6; ++k) e.state[k] = s.state[k];
    for (int k = 0; k < 4; ++k) {
      e.command[k] = u[k];
      e.ref[k] = s.target[k];
    }
    e.state_age_s = stateAgeNs(s, now_ns, wall_now) * 1e-9;
    e.rejected_samples = s.rejected;
    e.discarded_old_seq = s.state_filter.discardedOld() + s.target_filter.discardedOld();
    e.seq_gaps = s.state_filter.gaps();
  };
  for (std::size_t m = 0; m < member_slots_.size(); ++m)
    entry(slots_[member_slots_[m]], modes_[m], commands_[m]);
  for (int i : stale_slots_) entry(slots_[i], silentMode(slots_[i]), Vec4::Zero());
  for (int i : grounded_slots_) entry(slots_[i], fleetmpc_msg_MODE_GROUNDED, Vec4::Zero());
  st.drones._buffer = status_entries_.data();
  st.drones._length = n;
  st.drones._maximum = kMaxDrones;
  st.drones._release = false;
  if (dropped_events_ > 0 && n_events_ == kMaxEvents) {
    char text[64];
    std::snprintf(text, sizeof text, "%u more events dropped", dropped_events_);
    copyText(events_[kMaxEvents - 1].code, "events_dropped");
    copyText(events_[kMaxEvents - 1].text, text);
    events_[kMaxEvents - 1].drone_id = -1;
  }
  st.events._buffer = events_.data();
  st.events._length = n_events_;
  st.events._maximum = kMaxEvents;
  st.events._release = false;
  // Acks whose journal write is done (or that wait for none) go out; a failed write turns an
  // accepted ack into journal_failed: the target is in force but would not survive a restart.
  const uint64_t done = journal_ ? journal_->doneGeneration() : 0;
  const uint64_t ok = journal_ ? journal_->okGeneration() : 0;
  uint32_t n_out = 0;
  int kept = 0;
  for (int i = 0; i < n_acks_; ++i) {
    QueuedAck& q = acks_[i];
    if (q.gen != 0 && q.gen > done) {
      acks_[kept++] = q;
      continue;
    }
    fleetmpc_msg_TargetAck& a = ack_out_[n_out++];
    a = q.ack;
    if (q.gen != 0 && q.gen > ok) {
      a.accepted = false;
      copyText(a.code, "journal_failed");
      copyText(a.text, "in force, but the journal write failed (serve log): lost on a restart");
    }
  }
  n_acks_ = kept;
  st.target_acks._buffer = ack_out_.data();
  st.target_acks._length = n_out;
  st.target_acks._maximum = kMaxAcks;
  st.target_acks._release = false;
  dds_write(status_writer_, &st);
  n_events_ = 0;
  dropped_events_ = 0;

  if (!out) return;
  const FleetController& fc = fleet_.controller();
  const int stages = std::min(fc.solver().stages(), kMaxPlanPoints - 1);
  for (std::size_t m = 0; m < member_slots_.size(); ++m) {
    fleetmpc_msg_PredictedPlan plan{};
    plan.drone_id = static_cast<uint32_t>(slots_[member_slots_[m]].id);
    plan.seq = ++plan_seq_;
    plan.stamp_ns = stamp;
    plan.stage_dt = fc.solver().dtau();
    for (int k = 0; k <= stages; ++k) {
      const Vec3 p = fc.predictedPosition(static_cast<int>(m), k);
      plan_points_[k] = {p[0], p[1], p[2]};
    }
    plan.points._buffer = plan_points_.data();
    plan.points._length = static_cast<uint32_t>(stages + 1);
    plan.points._maximum = kMaxPlanPoints;
    plan.points._release = false;
    dds_write(plan_writer_, &plan);
  }
}

Vec6 FleetManager::trackedTarget(DroneSlot& s, int i, double t) {
  if (!paths_) return s.target;
  // Re-plan after this many updates with the carrot blocked, at most once a second (hysteresis),
  // and a second after a refusal (the drone was inside the keep-out, pushed by another).
  constexpr int kBlockedUpdates = 3;
  constexpr double kReplanEvery = 1.0;
  const Vec3 goal = s.target.head<3>(), p = s.state.head<3>();
  const bool new_goal = !s.has_planned_goal || (goal - s.planned_goal).norm() > 1e-9;
  const bool again =
      !new_goal && !s.path_wanted && !s.stall.yielding() && t - s.last_plan_t >= kReplanEvery &&
      (s.path_failed || (s.tracker.active() && s.blocked_updates >= kBlockedUpdates));
  // Stalled behind a parked drone, or a silent one (an obstacle at its braking envelope): planned
  // round it, as `run` does (StallReplan's hysteresis); in a mutual stall with a drone en route
  // the larger id waits off the other's path (the wait point is searched on the worker).
  StallAction action = StallAction::kNone;
  if (!new_goal && !s.path_wanted) {
    nearby_.clear();
    for (std::size_t j = 0; j < slots_.size(); ++j) {
      const DroneSlot& o = slots_[j];
      if (static_cast<int>(j) == i || !o.joined || o.grounded) continue;
      NearbyDrone n;
      n.id = o.id;
      n.position = o.state.head<3>();
      n.speed = o.state.segment<2>(4).norm();
      if (silent(o)) {
        n.parked = true;
        n.speed = 0.0;  // it hovers within its envelope: parked wherever it is
        if (o.has_envelope) {
          n.envelope = o.envelope.chain.data();
          n.envelope_points = SilentDroneEnvelope::kChainPoints;
        }
      } else {
        const bool waiting = o.stall.yielding() && o.tracker.active() &&
                             (o.tracker.path().back() - n.position).norm() <= 2.0 * kArrivalRadius;
        n.parked = (!o.tracker.active() && !o.path_wanted) || waiting ||
                   (o.target.head<3>() - n.position).norm() <= 2.0 * kArrivalRadius;
        if (o.tracker.active()) {
          n.path = o.tracker.path().data();
          n.path_points = static_cast<int>(o.tracker.path().size());
        }
      }
      nearby_.push_back(n);
    }
    action = s.stall.update(t, s.last_plan_t, s.id, p, s.state.segment<2>(4).norm(), goal, s.carrot,
                            s.tracker.active(), nearby_.data(), static_cast<int>(nearby_.size()),
                            &blockers_);
    if (again && action == StallAction::kRound) action = StallAction::kNone;
  }
  const bool around = action == StallAction::kRound;
  if (action == StallAction::kYield) {
    const NearbyDrone& o = nearby_[s.stall.yieldOther()];
    const double away = s.stall.waitAway();
    s.path_gen = o.path_points > 0
                     ? paths_->requestWait(i, p, o.path, o.path_points, o.position, away,
                                           s.stall.settings().wait_radius, blockers_.data(),
                                           static_cast<int>(blockers_.size()))
                     : paths_->requestWait(i, p, &o.position, 1, o.position, away,
                                           s.stall.settings().wait_radius, blockers_.data(),
                                           static_cast<int>(blockers_.size()));
    s.path_wanted = true;
    s.path_around = false;
    s.path_wait = true;
    s.last_plan_t = t;
    ++yields_;
  } else if (new_goal || again || around || action == StallAction::kResume) {
    if (new_goal) {
      s.tracker.clear();
      s.hold = p;
      s.stall.newTarget();
    }
    if (around) {
      s.stall.tried();
    } else {
      s.stall.planned();
    }
    s.has_planned_goal = true;
    s.planned_goal = goal;
    s.path_gen =
        around ? paths_->request(i, p, goal, blockers_.data(), static_cast<int>(blockers_.size()))
               : paths_->request(i, p, goal);
    s.path_wanted = true;
    s.path_around = around;
    s.path_wait = false;
    s.path_failed = false;
    s.blocked_updates = 0;
    s.last_plan_t = t;
    if (around) ++drone_replans_;
  }
  if (s.path_wanted) {
    bool ok = false;
    double seconds = 0.0;
    if (paths_->take(i, s.path_gen, &s.path_buf, &ok, &seconds)) {
      s.path_wanted = false;
      ++paths_planned_;
      max_plan_s_ = std::max(max_plan_s_, seconds);
      char text[112];
      if (ok && s.path_wait) {
        const Vec3 w = s.path_buf.back();
        s.stall.setWait(w);
        s.tracker.setPath(std::move(s.path_buf));
        s.path_buf.clear();
        std::snprintf(text, sizeof text,
                      "gives way: waits at (%.2f, %.2f, %.2f) off the way of "
                      "the drone it stalled on",
                      w.x(), w.y(), w.z());
        event(s.id, "path_yield", text);
      } else if (s.path_wait) {
        s.stall.endYield();  // no place to wait: it keeps its path (the try counted)
        event(s.id, "path_yield", "no place to wait off the other's way: keeps its path");
      } else if (ok) {
        s.tracker.setPath(std::move(s.path_buf));
        s.path_buf.clear();
        if (s.path_around) {
          std::snprintf(text, sizeof text, "planned round the drones parked ahead (try %d of %d)",
                        s.stall.replans(), s.stall.settings().max_replans);
          event(s.id, "path_replanned", text);
        }
      } else if (s.path_around && s.tracker.active()) {
        // The parked drones close every way for now: it keeps its path and waits (the try
        // counts, so that a closed way is not searched on every update).
        std::snprintf(text, sizeof text,
                      "no way round the drones parked ahead (try %d of %d): keeps its path",
                      s.stall.replans(), s.stall.settings().max_replans);
        event(s.id, "path_replanned", text);
      } else {
        s.tracker.clear();
        s.path_failed = true;
        std::snprintf(text, sizeof text, "no path from (%.2f, %.2f, %.2f): tracks its target",
                      p.x(), p.y(), p.z());
        event(s.id, "path_refused", text);
      }
    }
  }
  if (!s.tracker.active()) {
    if (!s.path_wanted) return s.target;
    Vec6 h = s.target;  // holds until its path exists
    h.head<3>() = s.hold;
    h.tail<2>().setZero();
    return h;
  }
  Vec6 tracked = s.target;
  tracked.head<3>() = s.tracker.carrot(p, lookahead_, *map_->planner, map_->sigmoid.d);
  s.carrot = tracked.head<3>();
  s.blocked_updates = s.tracker.blocked() ? s.blocked_updates + 1 : 0;
  if ((tracked.head<3>() - goal).norm() > 1e-9) tracked.tail<2>().setZero();  // en route
  return tracked;
}

void FleetManager::checkPlans() {
  // As `run` (PlanChecker): predictions, the segments between them and the braking path of the
  // command about to be sent, against the map and between the members. A failed update is the
  // hover failsafe already (the caller skips the check then).
  const FleetController& c = fleet_.controller();
  const std::size_t n = member_slots_.size();
  plan_checker_->check(c, states_, commands_, true, &unsafe_);
  const std::vector<PlanVerdict>& why = plan_checker_->verdicts();
  const double pair_d = cfg_.scenario.pair_avoidance.sigmoid.d;
  bool any = false;
  for (std::size_t m = 0; m < n; ++m) {
    DroneSlot& s = slots_[member_slots_[m]];
    const bool bad = unsafe_[m] != 0;
    any = any || bad;
    if (bad) {
      commands_[m].setZero();  // the drone's own hover
      modes_[m] = fleetmpc_msg_MODE_BRAKE;
      ++plan_unsafe_commands_;
    }
    if (bad != s.plan_unsafe) {
      s.plan_unsafe = bad;
      char text[160];
      const PlanVerdict& v = why[m];
      const int other = v.other >= 0 ? slots_[member_slots_[v.other]].id : -1;
      switch (bad ? v.fault : PlanFault::kNone) {
        case PlanFault::kMapStage:
          std::snprintf(text, sizeof text,
                        "stage %d at (%.2f, %.2f, %.2f) %.2f m from the map: brake", v.stage,
                        v.at.x(), v.at.y(), v.at.z(), v.distance);
          break;
        case PlanFault::kMapSegment:
          std::snprintf(text, sizeof text,
                        "between stages %d and %d at (%.2f, %.2f, %.2f) %.2f m from the map: brake",
                        v.stage, v.stage + 1, v.at.x(), v.at.y(), v.at.z(), v.distance);
          break;
        case PlanFault::kMapBraking:
          std::snprintf(text, sizeof text,
                        "braking path at t = %.2f s at (%.2f, %.2f, %.2f) %.2f m from the map: "
                        "brake",
                        v.t, v.at.x(), v.at.y(), v.at.z(), v.distance);
          break;
        case PlanFault::kPairStage:
          std::snprintf(text, sizeof text,
                        "stage %d %.2f m from drone %d's plan (pair keep-out %.2f m): brake",
                        v.stage, v.distance, other, pair_d);
          break;
        case PlanFault::kPairBraking:
          std::snprintf(text, sizeof text,
                        "braking path %.2f m from drone %d's plan (pair keep-out %.2f m): brake",
                        v.distance, other, pair_d);
          break;
        case PlanFault::kNotOk:
          std::snprintf(text, sizeof text, "update not ok: brake");
          break;
        case PlanFault::kNone:
          std::snprintf(text, sizeof text, "plan clear of the keep-outs again");
          break;
      }
      event(s.id, bad ? "plan_unsafe" : "plan_safe", text);
    }
  }
  // As `run`: a plan unsafe for kUnsafeUpdates in a row is a bad local solution; the next update
  // starts again from the braking guess.
  constexpr int kUnsafeUpdates = 3;
  unsafe_run_ = any ? unsafe_run_ + 1 : 0;
  if (unsafe_run_ >= kUnsafeUpdates) {
    fleet_.mutableController().dropWarmStart();
    unsafe_run_ = 0;
  }
}

ManagerReport FleetManager::run() {
  const int64_t start = monotonicNs();
  const int64_t end =
      opt_.duration_s > 0 ? start + static_cast<int64_t>(opt_.duration_s * 1e9) : INT64_MAX;
  int64_t next_due = start;
  int64_t last_lockstep_stamp = INT64_MIN;
  bool started_lockstep = false;
  std::array<dds_attach_t, 4> triggered{};
  if (!opt_.quiet) {
    std::fprintf(stderr, "[serve] domain %d, %zu configured drones, period %.3f s%s%s%s\n",
                 cfg_.service.domain_id, slots_.size(), cfg_.controlPeriod(),
                 opt_.lockstep ? ", lock-step" : "", cfg_.map_source.empty() ? "" : ", map ",
                 cfg_.map_source.c_str());
  }
  int64_t last_woke = start;
  while (!stopRequested()) {
    int64_t now = monotonicNs();
    if (now >= end) break;
    // Bounded waits: a stop request and the next deadline are never missed by more than 50 ms.
    int64_t wait = 50'000'000;
    if (!opt_.lockstep) wait = std::min(wait, std::max<int64_t>(0, next_due - now));
    // With every ack of this update used, the target samples wait in the reader: their
    // condition leaves the waitset meanwhile (it would wake the loop at once, over and over).
    if ((n_acks_ < kMaxAcks) != target_attached_) {
      target_attached_ = !target_attached_;
      if (target_attached_) {
        ddsCheck(dds_waitset_attach(waitset_, target_condition_, target_reader_), "waitset attach");
      } else {
        ddsCheck(dds_waitset_detach(waitset_, target_condition_), "waitset detach");
      }
    }
    dds_waitset_wait(waitset_, triggered.data(), triggered.size(), wait);
    // The wait is at most 50 ms and an update a few: a much longer time since the last wake-up
    // is the manager's own stall (SIGSTOP, a starved machine). The drivers' leases ran out
    // meanwhile in the manager's DDS threads and its readers dropped samples, so the lost, found
    // and gaps that follow are its own: said first.
    const int64_t woke = monotonicNs();
    if (!opt_.lockstep &&
        woke - last_woke - wait > static_cast<int64_t>(cfg_.service.liveliness_lease * 1e9)) {
      char text[96];
      std::snprintf(text, sizeof text,
                    "its loop stalled %.3f s (stopped, starved, a long update): lost/found/gaps "
                    "may be its own",
                    (woke - last_woke) * 1e-9);
      event(-1, "manager_stalled", text);
    }
    last_woke = woke;
    takeStates();
    takeTargets();
    takeOperatorCommands();
    takeHealth(monotonicNs());
    for (DroneSlot& s : slots_) {
      if (s.pose_reader.get() > 0) takePoses(s);
    }
    now = monotonicNs();
    checkHealth(now, wallNs());
    log_limiter_.flush(now * 1e-9);
    flushDdsLog(now * 1e-9);
    if (opt_.lockstep) {
      // Start once every configured drone joined (as `run` starts with all of them), then run
      // one update per simulated step, when every joined drone has its new state.
      bool all_joined = true, all_fresh = true, any = false;
      int64_t stamp = INT64_MIN;
      for (const DroneSlot& s : slots_) {
        all_joined = all_joined && s.joined;
        if (!s.joined) continue;
        any = true;
        all_fresh = all_fresh && s.fresh && s.state_stamp_ns > last_lockstep_stamp;
        stamp = std::max(stamp, s.state_stamp_ns);
      }
      started_lockstep = started_lockstep || all_joined;
      if (started_lockstep && any && all_fresh) {
        update(stamp * 1e-9, stamp, now);
        last_lockstep_stamp = stamp;
        if (opt_.after_update) opt_.after_update(updates_);
      }
      continue;
    }
    if (now < next_due) continue;
    // Also without drones: the status (and its events, e.g. a target for an unknown drone) goes
    // out.
    update((next_due - start) * 1e-9, wallNs(), now);
    if (opt_.after_update) opt_.after_update(updates_);
    // Absolute deadlines: the schedule never drifts; an update that ends after the next deadline
    // is a miss, and the deadlines it overran are skipped (not run late in a burst).
    const int64_t due = next_due;
    next_due += period_ns_;
    const int64_t finished = monotonicNs();
    const double late_ms = (now - due) * 1e-6, took_ms = (finished - now) * 1e-6;
    max_start_late_ms_ = std::max(max_start_late_ms_, late_ms);
    max_update_ms_ = std::max(max_update_ms_, took_ms);
    if (next_due <= finished && !opt_.quiet) {
      std::fprintf(stderr,
                   "[serve] deadline miss at update %llu: started %.1f ms late, ran %.1f ms\n",
                   static_cast<unsigned long long>(updates_), late_ms, took_ms);
    }
    while (next_due <= finished) {
      ++deadline_misses_;
      next_due += period_ns_;
    }
  }
  ManagerReport r;
  r.updates = updates_;
  r.deadline_misses = deadline_misses_;
  r.rebuilds = static_cast<uint64_t>(fleet_.rebuilds());
  r.in_place_resizes = static_cast<uint64_t>(fleet_.inPlaceResizes());
  const Percentiles p = percentiles(solve_us_);
  r.solve_us_p50 = p.median;
  r.solve_us_p99 = p.p99;
  r.solve_us_max = p.max;
  r.max_start_late_ms = max_start_late_ms_;
  r.max_update_ms = max_update_ms_;
  r.brake_commands = brake_commands_;
  r.plan_unsafe_commands = plan_unsafe_commands_;
  r.paths_planned = paths_planned_;
  r.max_plan_s = max_plan_s_;
  r.drone_replans = drone_replans_;
  r.yields = yields_;
  return r;
}

}  // namespace

ManagerReport runFleetManager(const FleetConfig& config, const ManagerOptions& options) {
  Journal loaded;
  JournalResume resumed;
  const bool journaled = !options.journal_path.empty();
  if (journaled) {
    // Corrupt or unreadable: ConfigError naming the file (serve exits 2), before any DDS traffic.
    const bool found = loadJournal(options.journal_path, &loaded);
    std::vector<int> ids;
    for (const DroneSpec& d : config.scenario.drones) ids.push_back(d.id);
    // Lock-step: the fleet clock is the simulated time, unknown before the first update (which
    // applies the due steps).
    resumed = resumeJournal(loaded, ids, options.lockstep ? INT64_MIN : wallNs());
    for (const std::string& w : resumed.warnings)
      std::fprintf(stderr, "[serve] journal %s: warning: %s\n", options.journal_path.c_str(),
                   w.c_str());
    std::fprintf(stderr, "[serve] journal %s: %s, resumed %d targets and %d scheduled steps\n",
                 options.journal_path.c_str(), found ? "read" : "none yet", resumed.targets,
                 resumed.steps);
  }
  FleetManager m(config, options, journaled ? &resumed.journal : nullptr);
  return m.run();
}

}  // namespace fleetmpc::service
