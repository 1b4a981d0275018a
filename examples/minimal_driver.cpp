// A minimal drone driver for the fleetmpc DDS service: subscribes the VelocityCommand samples of
// one drone id and publishes that drone's DroneState at 100 Hz, the drone being a trivial
// integrator of the commanded body velocities (a real driver sends the command to its autopilot
// and publishes the autopilot's estimate instead). QoS as the service's simulator offers it (the
// manager requests a state deadline and a liveliness lease).
//   minimal_driver [DRONE_ID [DOMAIN [SECONDS]]]
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "fleetmpc/service/dds_support.hpp"

int main(int argc, char** argv) {
  using namespace fleetmpc;
  using namespace fleetmpc::service;
  const int id = argc > 1 ? std::atoi(argv[1]) : 0;
  const int domain = argc > 2 ? std::atoi(argv[2]) : 0;
  const double seconds = argc > 3 ? std::atof(argv[3]) : 1e9;
  const double rate = 100.0, lease = 0.5;  // service defaults: state_rate, liveliness_lease

  installStopHandlers();
  FleetTopics dds(domain, TopicNames{});
  QosOptions qos;
  qos.deadline_s = 2.0 / rate;
  qos.liveliness_lease_s = lease;
  Entity state_writer = makeStateEndpoint(dds.participant, dds.state, Role::kWriter, qos);
  Entity command_reader = makeCommandEndpoint(dds.participant, dds.command, Role::kReader);

  Vec6 x = (Vec6() << 0, 0, 1, 0, 0, 0).finished();  // x, y, z, psi, vx, vy
  Vec4 u = Vec4::Zero();                             // u_f, u_s, u_z, u_psi
  uint64_t seq = 0, commands = 0;
  const double dt = 1.0 / rate;
  int64_t next = monotonicNs();
  for (int k = 0; k * dt < seconds && !stopRequested(); ++k) {
    void* samples[16] = {nullptr};
    dds_sample_info_t infos[16];
    const int n = dds_take(command_reader, samples, infos, 16, 16);
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto& c = *static_cast<const fleetmpc_msg_VelocityCommand*>(samples[i]);
      if (static_cast<int>(c.drone_id) != id) continue;
      u << c.u_f, c.u_s, c.u_z, c.u_psi;
      ++commands;
    }
    if (n > 0) dds_return_loan(command_reader, samples, n);
    // The drone: body velocities follow the command at once (an integrator in position and yaw).
    const double c = std::cos(x[3]), s = std::sin(x[3]);
    x[4] = u[0];
    x[5] = u[1];
    x[0] += dt * (c * u[0] - s * u[1]);
    x[1] += dt * (s * u[0] + c * u[1]);
    x[2] += dt * u[2];
    x[3] += dt * u[3];
    fleetmpc_msg_DroneState m{};
    m.drone_id = static_cast<uint32_t>(id);
    m.seq = ++seq;
    m.stamp_ns = wallNs();
    setStateFields(m, x);
    ddsCheck(dds_write(state_writer, &m), "write state");
    next += static_cast<int64_t>(dt * 1e9);
    sleepUntilMonotonic(next);
  }
  std::printf("minimal_driver: drone %d, %llu states published, %llu commands taken\n", id,
              static_cast<unsigned long long>(seq), static_cast<unsigned long long>(commands));
  return 0;
}
