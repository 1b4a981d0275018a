#include "service_config.hpp"

#include "map_scenario.hpp"

#include <yaml-cpp/yaml.h>

#include "fleetmpc/core/yaml_duplicates.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <set>
#include <sstream>
#include <utility>

namespace fleetmpc::service {
namespace {

std::string readFile(const std::string& path, const char* what) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open the " + what);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Same message style as the scenario reader: FILE: KEY: fault (value, line).
class Keys {
 public:
  explicit Keys(std::string source) : source_(std::move(source)) {}
  [[noreturn]] void fail(const std::string& key, const std::string& fault) const {
    throw ConfigError(source_ + ": " + key + ": " + fault);
  }
  static std::string describe(const YAML::Node& n) {
    std::string what = n.IsScalar()     ? "'" + n.Scalar() + "'"
                       : n.IsSequence() ? "a list"
                       : n.IsMap()      ? "a map"
                                        : "nothing";
    if (n.Mark().line >= 0) what += " (line " + std::to_string(n.Mark().line + 1) + ")";
    return what;
  }
  void allowed(const YAML::Node& n, const std::string& path, const std::set<std::string>& keys,
               const std::set<std::string>& required = {}) const {
    if (!n.IsMap()) fail(path, "must be a map, got " + describe(n));
    for (const auto& kv : n) {
      if (!kv.first.IsScalar()) fail(path, "keys must be names, got " + describe(kv.first));
      const std::string k = kv.first.Scalar();
      if (!keys.count(k)) {
        std::string list;
        for (const auto& a : keys) list += (list.empty() ? "" : ", ") + a;
        fail(path + "." + k, "unknown key (allowed: " + list + ")");
      }
    }
    for (const auto& r : required) {
      if (!n[r]) fail(path + "." + r, "missing required key");
    }
  }
  /// A number in [lo, hi] (lo excluded when lo_open): "must be in [lo, hi] UNIT, got VALUE".
  double number(const YAML::Node& n, const std::string& path, double lo, double hi,
                bool lo_open = false, const char* unit = "") const {
    double v = 0.0;
    bool ok = n.IsScalar();
    if (ok) {
      try {
        v = n.as<double>();
      } catch (const YAML::Exception&) {
        ok = false;
      }
    }
    if (!ok) fail(path, "must be a number, got " + describe(n));
    if (!std::isfinite(v)) fail(path, "must be finite, got " + describe(n));
    if (v < lo || v > hi || (lo_open && v == lo)) {
      std::ostringstream range;
      range << (lo_open ? "(" : "[") << lo << ", " << hi << "]" << (*unit ? " " : "") << unit;
      fail(path, "must be in " + range.str() + ", got " + describe(n));
    }
    return v;
  }
  int integer(const YAML::Node& n, const std::string& path, long lo, long hi) const {
    long v = 0;
    bool ok = n.IsScalar();
    if (ok) {
      try {
        v = n.as<long>();
      } catch (const YAML::Exception&) {
        ok = false;
      }
    }
    if (!ok) fail(path, "must be an integer, got " + describe(n));
    if (v < lo || v > hi) {
      fail(path, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                     "], got " + describe(n));
    }
    return static_cast<int>(v);
  }
  bool boolean(const YAML::Node& n, const std::string& path) const {
    try {
      if (n.IsScalar()) return n.as<bool>();
    } catch (const YAML::Exception&) {
    }
    fail(path, "must be true or false, got " + describe(n));
  }
  std::string text(const YAML::Node& n, const std::string& path) const {
    if (!n.IsScalar()) fail(path, "must be a string, got " + describe(n));
    return n.Scalar();
  }

 private:
  std::string source_;
};

constexpr double kBig = 1e6;

void readService(const Keys& k, const YAML::Node& n, FleetConfig& c) {
  const std::string p = "service";
  k.allowed(n, p,
            {"domain_id", "topic_prefix", "manager_id", "control_period", "state_rate",
             "stale_after", "state_timeout", "watchdog", "liveliness_lease", "sim_latency",
             "shared_clock", "bridged_drones", "limits", "ros2", "journal", "security"});
  ServiceSettings& s = c.service;
  if (n["domain_id"]) s.domain_id = k.integer(n["domain_id"], p + ".domain_id", 0, 230);
  if (n["topic_prefix"]) s.topic_prefix = k.text(n["topic_prefix"], p + ".topic_prefix");
  if (n["manager_id"]) s.manager_id = k.integer(n["manager_id"], p + ".manager_id", 0, 1 << 30);
  if (n["control_period"]) {
    c.scenario.solver.sampling_period =
        k.number(n["control_period"], p + ".control_period", 0.005, 1.0, false, "s");
  }
  if (n["state_rate"])
    s.state_rate = k.number(n["state_rate"], p + ".state_rate", 1.0, 1000.0, false, "Hz");
  if (n["stale_after"])
    s.stale_after = k.number(n["stale_after"], p + ".stale_after", 0.0, 5.0, true, "s");
  if (n["state_timeout"]) {
    s.state_timeout = k.number(n["state_timeout"], p + ".state_timeout", 0.0, 60.0, true, "s");
  }
  if (s.state_timeout < s.stale_after) {
    k.fail(p + ".state_timeout", "must be in [stale_after (" + std::to_string(s.stale_after) +
                                     "), 60] s, got " + std::to_string(s.state_timeout));
  }
  if (n["watchdog"]) s.watchdog = k.number(n["watchdog"], p + ".watchdog", 0.0, 5.0, true, "s");
  if (n["liveliness_lease"]) {
    s.liveliness_lease =
        k.number(n["liveliness_lease"], p + ".liveliness_lease", 0.0, 60.0, true, "s");
  }
  if (n["sim_latency"])
    s.sim_latency = k.number(n["sim_latency"], p + ".sim_latency", 0.0, 1.0, false, "s");
  if (n["shared_clock"]) s.shared_clock = k.boolean(n["shared_clock"], p + ".shared_clock");
  if (const YAML::Node b = n["bridged_drones"]) {
    const std::string bp = p + ".bridged_drones";
    if (b.IsScalar() && b.Scalar() == "all") {
      s.all_bridged = true;
    } else if (b.IsSequence()) {
      for (std::size_t i = 0; i < b.size(); ++i) {
        const int id = k.integer(b[i], bp + "[" + std::to_string(i) + "]", 0, 1000000);
        if (s.bridged(id)) k.fail(bp, "drone " + std::to_string(id) + " is listed twice");
        s.bridged_drones.push_back(id);
      }
    } else {
      k.fail(bp, "must be 'all' or a list of drone ids, got " + k.describe(b));
    }
  }
  if (n["journal"]) {
    s.journal = k.text(n["journal"], p + ".journal");
    if (s.journal.empty()) k.fail(p + ".journal", "must be a path, got ''");
  }
  if (const YAML::Node sec = n["security"]) {
    const std::string sp = p + ".security";
    k.allowed(sec, sp,
              {"folder", "identity_ca", "identity_certificate", "private_key", "permissions_ca",
               "governance", "permissions"});
    SecuritySettings& x = s.security;
    using Field = std::pair<const char*, std::string*>;
    for (auto [key, field] :
         std::initializer_list<Field>{{"folder", &x.folder},
                                      {"identity_ca", &x.identity_ca},
                                      {"identity_certificate", &x.identity_certificate},
                                      {"private_key", &x.private_key},
                                      {"permissions_ca", &x.permissions_ca},
                                      {"governance", &x.governance},
                                      {"permissions", &x.permissions}}) {
      if (!sec[key]) continue;
      *field = k.text(sec[key], sp + "." + key);
      if (field->empty()) k.fail(sp + "." + key, "must be a path, got ''");
    }
    if (!x.enabled()) k.fail(sp, "needs a folder or the files (allowed: folder, identity_ca, ...)");
    const int own =
        !x.identity_certificate.empty() + !x.private_key.empty() + !x.permissions.empty();
    if (own != 0 && own != 3) {
      k.fail(sp, "identity_certificate, private_key and permissions go together (one identity)");
    }
    if (x.folder.empty()) {
      for (auto [key, field] : std::initializer_list<Field>{{"identity_ca", &x.identity_ca},
                                                            {"permissions_ca", &x.permissions_ca},
                                                            {"governance", &x.governance}}) {
        if (field->empty()) k.fail(sp + "." + key, "missing required key (no folder given)");
      }
    }
  }
  if (const YAML::Node l = n["limits"]) {
    k.allowed(l, p + ".limits", {"max_abs_position", "max_speed"});
    if (l["max_abs_position"]) {
      s.limits.max_abs_position =
          k.number(l["max_abs_position"], p + ".limits.max_abs_position", 0.0, 1e4, true, "m");
    }
    if (l["max_speed"]) {
      s.limits.max_speed =
          k.number(l["max_speed"], p + ".limits.max_speed", 0.0, 100.0, true, "m/s");
    }
  }
  if (const YAML::Node r = n["ros2"]) {
    k.allowed(r, p + ".ros2", {"cmd_vel", "pose_input", "prefix", "cmd_vel_units"});
    if (r["cmd_vel_units"]) {
      const std::string units = k.text(r["cmd_vel_units"], p + ".ros2.cmd_vel_units");
      if (units != "normalised" && units != "si")
        k.fail(p + ".ros2.cmd_vel_units", "must be normalised or si, got '" + units + "'");
      s.ros2.cmd_vel_si = units == "si";
    }
    if (r["cmd_vel"]) s.ros2.cmd_vel = k.boolean(r["cmd_vel"], p + ".ros2.cmd_vel");
    if (r["pose_input"]) s.ros2.pose_input = k.boolean(r["pose_input"], p + ".ros2.pose_input");
    if (r["prefix"]) s.ros2.prefix = k.text(r["prefix"], p + ".ros2.prefix");
  }
  // The state writer asserts liveliness with every sample: a lease shorter than two state
  // periods would expire between samples and make the drone leave and rejoin all the time.
  if (s.liveliness_lease < 2.0 / s.state_rate) {
    k.fail(p + ".liveliness_lease", "must be at least two state periods (2 / state_rate = " +
                                        std::to_string(2.0 / s.state_rate) + " s), got " +
                                        std::to_string(s.liveliness_lease));
  }
  // Topic names are prefix + a name of at most 17 characters; DDS allows 256.
  for (const auto& [key, prefix] :
       {std::pair<const char*, const std::string&>{"topic_prefix", s.topic_prefix},
        {"ros2.prefix", s.ros2.prefix}}) {
    if (prefix.empty() || prefix.size() > 64) {
      k.fail(p + "." + key, "must be 1 to 64 characters, got '" + prefix.substr(0, 80) + "' (" +
                                std::to_string(prefix.size()) + " characters)");
    }
  }
  for (const char ch : s.topic_prefix + s.ros2.prefix) {
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '/')) {
      k.fail(p, "topic prefixes may hold letters, digits, '_' and '/' only, got '" +
                    s.topic_prefix + "' / '" + s.ros2.prefix + "'");
    }
  }
}

}  // namespace

FleetConfig parseFleetConfig(const std::string& yaml_text, const std::string& source) {
  FleetConfig c;
  c.scenario = parseScenario(yaml_text, source);  // ignores `service:`
  const YAML::Node root = YAML::Load(yaml_text);  // valid: parseScenario read it
  const Keys k(source);
  try {
    if (root["service"]) readService(k, root["service"], c);
  } catch (const YAML::Exception& e) {  // a node of a shape the reader did not foresee
    throw ConfigError(source + ": line " + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  // A map the manager would not avoid is worse than an error: from text there is no file to
  // resolve it against (loadFleetConfig loads it).
  if (root["map"]) {
    k.fail("map", "a fleet configuration with a map must be read from its file (loadFleetConfig)");
  }
  for (const int id : c.service.bridged_drones) {
    const auto& d = c.scenario.drones;
    if (std::none_of(d.begin(), d.end(), [&](const DroneSpec& x) { return x.id == id; }))
      k.fail("service.bridged_drones",
             "drone " + std::to_string(id) + " is not a configured drone");
  }
  if (c.scenario.drones.size() > 64) {
    k.fail("drones", "the service handles at most 64 drones, got " +
                         std::to_string(c.scenario.drones.size()));
  }
  // The OCP at its largest: every configured drone a member, or silent and then carried as
  // SilentDroneEnvelope::kChainPoints static obstacles (6 states each), checked before anything
  // is built (Scenario::validate checks the members alone).
  const int n = static_cast<int>(c.scenario.drones.size());
  const int obstacles = static_cast<int>(c.scenario.obstacles.size());
  const double bytes = estimatedSolverBytes(6 * (SilentDroneEnvelope::kChainPoints * n + obstacles),
                                            4 * n, 2 * n, c.scenario.solver);
  if (bytes > kMaxSolverBytes) {
    k.fail("solver", "the service's OCP would need up to " +
                         std::to_string(static_cast<long>(bytes / 1048576.0)) + " MiB (" +
                         std::to_string(n) + " configured drones, " +
                         std::to_string(c.scenario.solver.stages) +
                         " stages, silent drones as obstacles), more than the limit of " +
                         std::to_string(static_cast<long>(kMaxSolverBytes / 1048576.0)) + " MiB");
  }
  // The drones keep their last command for the watchdog time when commands stop: the braking
  // envelopes and the braking-safe check predict exactly that.
  if (root["failsafe"] && root["failsafe"]["command_hold"]) {
    k.fail("failsafe.command_hold", "a fleet configuration takes it from service.watchdog");
  }
  c.scenario.failsafe.command_hold = c.service.watchdog;
  // SI cmd_vel: a horizontal velocity exists only for a model with a steady state.
  if (c.service.ros2.cmd_vel_si) {
    for (std::size_t i = 0; i < c.scenario.drones.size(); ++i) {
      const VelocityDroneParams m = c.scenario.drones[i].model.velocity();
      if (!(m.a_f < 0.0 && m.a_s < 0.0)) {
        k.fail("service.ros2.cmd_vel_units",
               "si needs a_f < 0 and a_s < 0 (a steady-state "
               "velocity) for every drone; drones[" +
                   std::to_string(i) + "] has a_f " + std::to_string(m.a_f) + ", a_s " +
                   std::to_string(m.a_s));
      }
    }
  }
  c.scenario.validate();  // control_period may have changed the sampling period
  return c;
}

Vec4 cmdVelValues(const Vec4& u, const VelocityDroneParams& m, bool si) {
  if (!si) return u;
  return Vec4(-m.b_f / m.a_f * u[0], -m.b_s / m.a_s * u[1], m.b_z * u[2], m.b_psi * u[3]);
}

namespace {
// service.journal and the service.security paths relative to the configuration file's folder.
FleetConfig resolvedAgainst(FleetConfig c, const std::string& path) {
  const auto resolve = [&](std::string& file) {
    const std::filesystem::path j(file);
    if (!file.empty() && j.is_relative())
      file = (std::filesystem::path(path).parent_path() / j).string();
  };
  resolve(c.service.journal);
  SecuritySettings& x = c.service.security;
  for (std::string* f : {&x.folder, &x.identity_ca, &x.identity_certificate, &x.private_key,
                         &x.permissions_ca, &x.governance, &x.permissions})
    resolve(*f);
  return c;
}
FleetConfig loadFleetConfigAsGiven(const std::string& path);
}  // namespace

FleetConfig loadFleetConfig(const std::string& path) {
  return resolvedAgainst(loadFleetConfigAsGiven(path), path);
}

namespace {
FleetConfig loadFleetConfigAsGiven(const std::string& path) {
  const std::string text = readFile(path, "fleet configuration");
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception&) {
    return parseFleetConfig(text, path);  // reports the YAML error with the file name
  }
  // parseFleetConfig reports keys given twice and alias cycles (which YAML::Clone would follow
  // forever).
  if (!root.IsMap() || !root["map"] || !findDuplicateKey(root).empty())
    return parseFleetConfig(text, path);
  // The same config without its map, then the map through the run's own wiring.
  YAML::Node without = YAML::Clone(root);
  without.remove("map");
  YAML::Emitter out;
  out << without;
  FleetConfig c = parseFleetConfig(out.c_str(), path);
  if (auto map = loadScenarioMap(path)) {
    restrictArenaToMap(*map, &c.scenario);  // the manager's targets are checked in it too
    buildPlanner(&*map, c.scenario);
    checkScenarioPoints(*map, c.scenario);  // as `run`: a bad start or target exits 2
    RunOptions opt;
    addMapToRun(*map, &opt);
    c.drone_costs = opt.drone_costs;
    c.map_source = map->source;
    c.map = std::make_shared<const ScenarioMap>(std::move(*map));
  }
  return c;
}
}  // namespace

SecurityFiles resolveSecurity(const ServiceSettings& s, const std::string& role_identity) {
  const SecuritySettings& x = s.security;
  if (!x.enabled()) {
    if (!s.identity.empty()) {
      throw ConfigError("--identity " + s.identity +
                        ": the fleet configuration has no service.security section");
    }
    return {};
  }
  const std::filesystem::path folder(x.folder);
  const auto pick = [&](const std::string& given, const std::string& in_folder) {
    return !given.empty() ? given : (folder / in_folder).string();
  };
  SecurityFiles f;
  f.identity_ca = pick(x.identity_ca, "ca.crt");
  f.permissions_ca = pick(x.permissions_ca, "ca.crt");
  f.governance = pick(x.governance, "governance.p7s");
  if (s.identity.empty() && !x.identity_certificate.empty()) {
    f.identity = "of service.security.identity_certificate";
    f.identity_certificate = x.identity_certificate;
    f.private_key = x.private_key;
    f.permissions = x.permissions;
  } else {
    f.identity = s.identity.empty() ? role_identity : s.identity;
    if (x.folder.empty()) {
      throw ConfigError("identity " + f.identity +
                        ": service.security has no folder to take NAME.crt, NAME.key and "
                        "NAME-permissions.p7s from");
    }
    f.identity_certificate = (folder / (f.identity + ".crt")).string();
    f.private_key = (folder / (f.identity + ".key")).string();
    f.permissions = (folder / (f.identity + "-permissions.p7s")).string();
  }
  // Never an unsecured (or half-configured) participant: every file must be there and readable.
  using File = std::pair<const std::string*, const char*>;
  for (auto [file, what] :
       std::initializer_list<File>{{&f.identity_ca, "identity CA"},
                                   {&f.identity_certificate, "identity certificate"},
                                   {&f.private_key, "private key"},
                                   {&f.permissions_ca, "permissions CA"},
                                   {&f.governance, "governance document"},
                                   {&f.permissions, "permissions document"}}) {
    std::ifstream in(*file);
    char c = 0;
    if (!in || !in.get(c)) {
      throw ConfigError(*file + ": cannot read the " + what + " (DDS Security identity " +
                        f.identity + ", service.security)");
    }
  }
  return f;
}

Mission parseMission(const std::string& yaml_text, const std::string& source) {
  const Keys k(source);
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source + ": not valid YAML: " + e.what());
  }
  const std::string duplicate = findDuplicateKey(root);
  if (!duplicate.empty()) throw ConfigError(source + ": " + duplicate);
  if (!root.IsMap()) k.fail("(top level)", "must be a map, got " + Keys::describe(root));
  k.allowed(root, "mission", {"name", "drones"}, {"name", "drones"});
  Mission m;
  m.name = k.text(root["name"], "name");
  const YAML::Node ds = root["drones"];
  if (!ds.IsSequence() || ds.size() == 0) {
    k.fail("drones", "must be a non-empty list, got " + Keys::describe(ds));
  }
  std::set<int> ids;
  for (std::size_t i = 0; i < ds.size(); ++i) {
    const std::string p = "drones[" + std::to_string(i) + "]";
    k.allowed(ds[i], p, {"id", "targets"}, {"id", "targets"});
    MissionDrone d;
    d.id = k.integer(ds[i]["id"], p + ".id", 0, 1 << 30);
    if (!ids.insert(d.id).second) k.fail(p + ".id", "duplicate drone id " + std::to_string(d.id));
    const YAML::Node ts = ds[i]["targets"];
    if (!ts.IsSequence() || ts.size() == 0 || ts.size() > kMaxMissionSteps) {
      k.fail(p + ".targets", "must be a list of 1 to " + std::to_string(kMaxMissionSteps) +
                                 " {t, state}, got " + Keys::describe(ts));
    }
    for (std::size_t j = 0; j < ts.size(); ++j) {
      const std::string tp = p + ".targets[" + std::to_string(j) + "]";
      k.allowed(ts[j], tp, {"t", "state"}, {"t", "state"});
      MissionStep s;
      s.t = k.number(ts[j]["t"], tp + ".t", 0.0, kBig);
      if (!d.steps.empty() && !(s.t > d.steps.back().t)) {
        k.fail(tp + ".t", "must increase, got " + Keys::describe(ts[j]["t"]));
      }
      const YAML::Node st = ts[j]["state"];
      if (!st.IsSequence() || (st.size() != 4 && st.size() != 6)) {
        k.fail(tp + ".state",
               "must be [x, y, z, psi] or [x, y, z, psi, vx, vy], got " + Keys::describe(st));
      }
      for (std::size_t e = 0; e < st.size(); ++e) {
        s.state[static_cast<int>(e)] =
            k.number(st[e], tp + ".state[" + std::to_string(e) + "]", -kBig, kBig);
      }
      d.steps.push_back(s);
    }
    m.drones.push_back(d);
  }
  return m;
}

Mission loadMission(const std::string& path) {
  return parseMission(readFile(path, "mission file"), path);
}

}  // namespace fleetmpc::service
