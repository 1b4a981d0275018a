#include "mocap_process.hpp"

#include <algorithm>
#include <array>
#include <cstdio>

#include "bridge_logic.hpp"
#include "dds_support.hpp"

namespace fleetmpc::bridge {
namespace {

using service::Entity;
using service::monotonicNs;
using service::wallNs;

constexpr int64_t kHealthPeriodNs = 100'000'000;

struct Body {
  Body(int body_id, const MocapSettings& s) : id(body_id), filter(s) {}
  int id = 0;
  MocapFilter filter;
  Entity topic, reader;
  uint64_t seq = 0;
  int64_t last_pose_wall = 0;
  long rejected = 0;
  std::vector<BridgeEvent> events;
  // Repeated rejections of one kind: one event a second with the count.
  std::string last_code;
  long unreported = 0;
  int64_t reported_ns = INT64_MIN / 2;
  // Its writers: the shared ones, or (secured) its own in its drone's partition.
  dds_entity_t state_writer = 0, health_writer = 0;
  // The pose writer that speaks for the body (the first heard), and a second one while both
  // publish: then no states at all until one of them is silent (which one is right is unknown).
  uint64_t owner = 0, intruder = 0;
  int64_t owner_ns = 0, intruder_ns = 0;
  bool duplicate = false;
  long intruder_samples = 0;
};

class Mocap {
 public:
  Mocap(const service::FleetConfig& c, const MocapOptions& o)
      : cfg_(c),
        o_(o),
        dds_(c.service.domain_id, names(c), service::resolveSecurity(c.service, "mocap")) {
    service::QosOptions q;
    q.liveliness_lease_s = c.service.liveliness_lease;
    q.deadline_s = 0.1;  // offered: mocap runs at 100 Hz or more
    // Secured, each drone's states and health go out in its own partition (the manager reads
    // them there; tools/make-certs.sh grants the mocap identity every drone's partition).
    if (!dds_.secured) {
      state_writer_ =
          service::makeStateEndpoint(dds_.participant, dds_.state, service::Role::kWriter, q);
      health_writer_ =
          service::makeHealthEndpoint(dds_.participant, dds_.health, service::Role::kWriter);
    }
    waitset_ = Entity(service::ddsCheck(dds_create_waitset(dds_.participant), "create waitset"));
    std::vector<int> ids = o.drones;
    if (ids.empty())
      for (const DroneSpec& d : c.scenario.drones) ids.push_back(d.id);
    bodies_.reserve(ids.size());
    for (int id : ids) {
      MocapSettings s = o.filter;
      const auto it = o.bodies.find(id);
      if (it != o.bodies.end()) s.body = it->second;
      bodies_.emplace_back(id, s);
      Body& b = bodies_.back();
      if (dds_.secured) {
        service::QosOptions own = q;
        own.partition = service::droneStatePartition(id);
        owned_.push_back(
            service::makeStateEndpoint(dds_.participant, dds_.state, service::Role::kWriter, own));
        b.state_writer = owned_.back();
        service::QosOptions health;
        health.partition = own.partition;
        owned_.push_back(service::makeHealthEndpoint(dds_.participant, dds_.health,
                                                     service::Role::kWriter, health));
        b.health_writer = owned_.back();
      } else {
        b.state_writer = state_writer_;
        b.health_writer = health_writer_;
      }
      const std::string name = service::ros2PoseTopic(c.service.ros2.prefix, id);
      b.topic = Entity(service::ddsCheck(
          dds_create_topic(dds_.participant, &geometry_msgs_msg_dds__PoseStamped__desc,
                           name.c_str(), nullptr, nullptr),
          ("create topic " + name).c_str()));
      b.reader = service::makeRosPoseEndpoint(dds_.participant, b.topic, service::Role::kReader);
      const dds_entity_t rc =
          service::ddsCheck(dds_create_readcondition(b.reader, DDS_ANY_STATE), "read condition");
      service::ddsCheck(dds_waitset_attach(waitset_, rc, b.reader), "waitset attach");
    }
  }

  MocapReport run() {
    const int64_t start = monotonicNs();
    const int64_t end =
        o_.duration_s > 0 ? start + static_cast<int64_t>(o_.duration_s * 1e9) : INT64_MAX;
    int64_t next_health = start;
    std::array<dds_attach_t, 8> triggered{};
    if (!o_.quiet)
      std::fprintf(stderr, "[mocap] %zu bodies, domain %d, poses on rt/%s<id>/pose\n",
                   bodies_.size(), cfg_.service.domain_id, cfg_.service.ros2.prefix.c_str());
    while (!service::stopRequested() && monotonicNs() < end) {
      dds_waitset_wait(waitset_, triggered.data(), triggered.size(), DDS_MSECS(10));
      for (Body& b : bodies_) take(b);
      for (const Body& b : bodies_) dds_write_flush(b.state_writer);
      for (Body& b : bodies_) resolveDuplicate(b, monotonicNs());
      const int64_t wall = wallNs();
      for (Body& b : bodies_) {
        std::string text;
        if (b.filter.checkLost(wall, &text)) {
          ++report_.losses;
          b.events.push_back({"pose_lost", text});
        }
      }
      const int64_t now = monotonicNs();
      for (Body& b : bodies_) {
        if (!b.events.empty() || now >= next_health) publishHealth(b, now);
      }
      if (now >= next_health) next_health = now + kHealthPeriodNs;
    }
    return report_;
  }

 private:
  static service::TopicNames names(const service::FleetConfig& c) {
    service::TopicNames n;
    n.prefix = c.service.topic_prefix;
    return n;
  }

  void take(Body& b) {
    void* samples[8] = {nullptr};
    dds_sample_info_t infos[8];
    const int n = dds_take(b.reader, samples, infos, 8, 8);
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      if (!fromOwner(b, infos[i].publication_handle, monotonicNs())) continue;
      const auto& ps = *static_cast<const geometry_msgs_msg_dds__PoseStamped_*>(samples[i]);
      MocapPose p;
      p.stamp_ns =
          static_cast<int64_t>(ps.header.stamp.sec) * 1000000000LL + ps.header.stamp.nanosec;
      // Unstamped (0): the writer's source timestamp, as the manager's own pose input does.
      if (p.stamp_ns == 0) p.stamp_ns = infos[i].source_timestamp;
      p.position = Vec3(ps.pose.position.x, ps.pose.position.y, ps.pose.position.z);
      p.qw = ps.pose.orientation.w;
      p.qx = ps.pose.orientation.x;
      p.qy = ps.pose.orientation.y;
      p.qz = ps.pose.orientation.z;
      p.body = ps.header.frame_id ? ps.header.frame_id : "";
      Vec6 x;
      std::string why, text;
      const MocapFilter::Verdict v = b.filter.add(p, &x, &why, &text);
      b.last_pose_wall = p.stamp_ns;
      if (!why.empty()) report(b, why, text);
      if (v == MocapFilter::Verdict::kRejected) {
        ++b.rejected;
        ++report_.rejected;
        continue;
      }
      if (v != MocapFilter::Verdict::kState) continue;
      fleetmpc_msg_DroneState s{};
      s.drone_id = static_cast<uint32_t>(b.id);
      s.seq = ++b.seq;
      s.stamp_ns = p.stamp_ns;  // measured then (the fleet clock)
      service::setStateFields(s, x);
      dds_write(b.state_writer, &s);
      ++report_.states;
    }
    if (n > 0) dds_return_loan(b.reader, samples, n);
  }

  // Two pose writers for one body (two mocap nodes, two bodies mapped to one id): as the
  // manager does for two state writers, nothing from either is flown on. A writer that was
  // silent for state_timeout is gone (a restarted mocap node): the new one speaks for the body.
  bool fromOwner(Body& b, uint64_t writer, int64_t now) {
    const auto timeout = static_cast<int64_t>(cfg_.service.state_timeout * 1e9);
    if (b.owner == 0 || writer == b.owner) {
      b.owner = writer;
      b.owner_ns = now;
      return !b.duplicate;
    }
    if (!b.duplicate && now - b.owner_ns > timeout) {
      b.owner = writer;
      b.owner_ns = now;
      b.events.push_back({"pose_writer_changed", "a new pose writer took over from a silent one"});
      return true;
    }
    b.intruder = writer;
    b.intruder_ns = now;
    ++b.intruder_samples;
    if (!b.duplicate) {
      b.duplicate = true;
      b.events.push_back({"pose_duplicate",
                          "a second writer publishes this body's pose: no states until one of "
                          "them is silent for state_timeout"});
    }
    return false;
  }

  void resolveDuplicate(Body& b, int64_t now) {
    if (!b.duplicate) return;
    const auto timeout = static_cast<int64_t>(cfg_.service.state_timeout * 1e9);
    if (now - b.intruder_ns > timeout) {
      b.duplicate = false;
      b.events.push_back({"pose_unique", "the second pose writer is silent (" +
                                             std::to_string(b.intruder_samples) +
                                             " poses ignored)"});
      b.intruder_samples = 0;
    } else if (now - b.owner_ns > timeout) {
      b.duplicate = false;
      b.owner = b.intruder;
      b.owner_ns = b.intruder_ns;
      b.intruder_samples = 0;
      b.events.push_back(
          {"pose_unique", "the first pose writer is silent: the second one speaks for the body"});
    }
  }

  void report(Body& b, const std::string& code, const std::string& text) {
    const int64_t now = monotonicNs();
    ++b.unreported;
    if (code != b.last_code || now - b.reported_ns >= 1'000'000'000) {
      b.events.push_back({code, b.unreported > 1 ? text + " (" + std::to_string(b.unreported) +
                                                       " since the last report)"
                                                 : text});
      b.unreported = 0;
      b.reported_ns = now;
      b.last_code = code;
    }
  }

  void publishHealth(Body& b, int64_t /*now*/) {
    fleetmpc_msg_DroneHealth h{};
    h.drone_id = static_cast<uint32_t>(b.id);
    h.source = fleetmpc_msg_HEALTH_SOURCE_MOCAP;
    h.seq = ++health_seq_;
    h.stamp_ns = wallNs();
    h.flying = fleetmpc_msg_FLYING_UNKNOWN;
    const bool tracking = b.filter.tracking();
    h.link = b.seq == 0 && !tracking ? fleetmpc_msg_LINK_WAITING
                                     : (tracking ? fleetmpc_msg_LINK_OK : fleetmpc_msg_LINK_LOST);
    h.battery_pct = -1.0;
    h.telemetry_age_s = b.last_pose_wall ? (wallNs() - b.last_pose_wall) * 1e-9 : -1.0;
    h.bad_datagrams = static_cast<uint64_t>(b.rejected);
    std::array<fleetmpc_msg_StatusEvent, 8> ev{};
    uint32_t n = 0;
    for (const BridgeEvent& e : b.events) {
      if (!o_.quiet)
        std::fprintf(stderr, "[mocap] drone %d: %s: %s\n", b.id, e.code.c_str(), e.text.c_str());
      if (n == ev.size()) continue;
      ev[n].drone_id = b.id;
      service::copyText(ev[n].code, e.code);
      service::copyText(ev[n].text, e.text);
      ++n;
    }
    b.events.clear();
    h.events._buffer = ev.data();
    h.events._length = n;
    h.events._maximum = static_cast<uint32_t>(ev.size());
    h.events._release = false;
    dds_write(b.health_writer, &h);
  }

  service::FleetConfig cfg_;
  MocapOptions o_;
  service::FleetTopics dds_;
  Entity state_writer_, health_writer_, waitset_;
  std::vector<Entity> owned_;  // secured: the bodies' own writers
  std::vector<Body> bodies_;
  uint64_t health_seq_ = 0;
  MocapReport report_;
};

}  // namespace

MocapReport runMocap(const service::FleetConfig& config, const MocapOptions& options) {
  Mocap m(config, options);
  return m.run();
}

}  // namespace fleetmpc::bridge
