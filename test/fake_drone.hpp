#pragma once
// What the fake drones of the bridge tests (fake_ardrone.hpp, fake_tello.hpp) share: the
// simulated plant (fleet/plant.hpp), a thread stepping it every 5 ms in real time, and the mocap's
// input: the true pose plus noise as a ROS 2 PoseStamped at 100 Hz, the truth kept for the
// comparison with `run`. A fake adds its protocol in step().
#include <atomic>
#include <cmath>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "dds_support.hpp"
#include "fleetmpc/fleet/plant.hpp"

namespace fleetmpc::e2e {

class FakePlant {
 public:
  struct TruthRow {
    int64_t wall_ns, mono_ns;
    Vec6 x;
    bool hovering;
  };
  struct Setup {
    int domain = 0, drone_id = 0;
    VelocityDroneParams model;
    Vec6 initial = Vec6::Zero();
    double pose_noise = 0.001;  // [m] mocap position noise (std)
    std::string ros_prefix = "drone";
    std::string frame_id;  // PoseStamped frame_id
    uint64_t seed = 42;
    service::SecurityFiles security;  // secured: the pose publisher's identity (pose-source)
  };
  explicit FakePlant(const Setup& s)
      : plant_(s.model, 0.0, 0.0, s.initial),
        dds_(s.domain, service::TopicNames{}, s.security),
        noise_std_(s.pose_noise),
        frame_id_(s.frame_id),
        rng_(s.seed) {
    const std::string name = service::ros2PoseTopic(s.ros_prefix, s.drone_id);
    pose_topic_ = service::Entity(dds_create_topic(dds_.participant,
                                                   &geometry_msgs_msg_dds__PoseStamped__desc,
                                                   name.c_str(), nullptr, nullptr));
    pose_writer_ =
        service::makeRosPoseEndpoint(dds_.participant, pose_topic_, service::Role::kWriter);
  }
  FakePlant(const FakePlant&) = delete;
  FakePlant& operator=(const FakePlant&) = delete;
  /// A derived fake calls stop() in its own destructor: the thread calls its step().
  virtual ~FakePlant() { stop(); }
  void start() {
    thread_ = std::thread([this] { loop(); });
  }
  void stop() {
    running_ = false;
    if (thread_.joinable()) thread_.join();
  }
  std::vector<TruthRow> truth() {
    std::lock_guard<std::mutex> l(m_);
    return truth_;
  }
  std::atomic<bool> poses_muted{false};  // markers occluded

 protected:
  static constexpr int64_t kStepNs = 5'000'000;
  /// Once, on the thread, before the first step (t: monotonic ns).
  virtual void begin(int64_t t) = 0;
  /// One step at monotonic t: take what the bridge sent, integrate dt, send telemetry when due.
  virtual void step(int64_t t, double dt) = 0;
  SimulatedDrone plant_;
  service::FleetTopics dds_;
  bool hovering_ = true;  // for the truth rows
  std::mutex m_;          // guards truth_ and what a fake shares with the test

 private:
  void loop() {
    int64_t t = service::monotonicNs(), next_pose = t;
    begin(t);
    while (running_) {
      step(t, kStepNs * 1e-9);
      if (t >= next_pose) {
        publishPose(t);
        next_pose += 10'000'000;  // mocap at 100 Hz
      }
      t += kStepNs;
      service::sleepUntilMonotonic(t);
    }
  }
  void publishPose(int64_t mono) {
    const Vec6 x = plant_.state();
    const int64_t wall = service::wallNs();
    {
      std::lock_guard<std::mutex> l(m_);
      truth_.push_back({wall, mono, x, hovering_});
    }
    if (poses_muted) return;
    geometry_msgs_msg_dds__PoseStamped_ ps{};
    ps.header.stamp.sec = static_cast<int32_t>(wall / 1000000000);
    ps.header.stamp.nanosec = static_cast<uint32_t>(wall % 1000000000);
    ps.header.frame_id = const_cast<char*>(frame_id_.c_str());
    ps.pose.position.x = x[0] + noise_(rng_) * noise_std_;
    ps.pose.position.y = x[1] + noise_(rng_) * noise_std_;
    ps.pose.position.z = x[2] + noise_(rng_) * noise_std_;
    ps.pose.orientation.w = std::cos(x[3] / 2);
    ps.pose.orientation.z = std::sin(x[3] / 2);
    dds_write(pose_writer_, &ps);
  }
  double noise_std_;
  std::string frame_id_;
  service::Entity pose_topic_, pose_writer_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
  std::thread thread_;
  std::atomic<bool> running_{true};
  std::vector<TruthRow> truth_;
};

}  // namespace fleetmpc::e2e
