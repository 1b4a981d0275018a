#include "journal.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

namespace fleetmpc::service {
namespace {

namespace fs = std::filesystem;

void appendState(std::string& out, const Vec6& x) {
  char buf[40];
  out += '[';
  for (int k = 0; k < 6; ++k) {
    std::snprintf(buf, sizeof buf, "%.17g", x[k]);
    out += buf;
    out += k < 5 ? ", " : "]";
  }
}

[[noreturn]] void fail(const std::string& source, const std::string& fault) {
  throw ConfigError(source + ": journal: " + fault);
}

Vec6 readState(const YAML::Node& n, const std::string& source, const std::string& key) {
  if (!n || !n.IsSequence() || n.size() != 6) fail(source, key + ": must be a list of 6 numbers");
  Vec6 x;
  for (int k = 0; k < 6; ++k) {
    double v = 0.0;
    try {
      v = n[k].as<double>();
    } catch (const YAML::Exception&) {
      fail(source, key + "[" + std::to_string(k) + "]: not a number");
    }
    if (!std::isfinite(v)) fail(source, key + "[" + std::to_string(k) + "]: not finite");
    x[k] = v;
  }
  return x;
}

template <class T>
T readScalar(const YAML::Node& n, const std::string& source, const std::string& key) {
  if (!n || !n.IsScalar()) fail(source, key + ": missing or not a number");
  try {
    return n.as<T>();
  } catch (const YAML::Exception&) {
    fail(source, key + ": not an integer ('" + n.Scalar() + "')");
  }
}

}  // namespace

std::string formatJournal(const Journal& j) {
  std::string out = "fleetmpc-journal: " + std::to_string(kJournalVersion) + "\ndrones:";
  if (j.drones.empty()) out += " []";
  out += '\n';
  for (const JournalDrone& d : j.drones) {
    out += "  - id: " + std::to_string(d.id) + "\n";
    if (d.has_target) {
      out += "    target: ";
      appendState(out, d.target);
      out += '\n';
    }
    out += "    pending:";
    if (d.pending.empty()) out += " []";
    out += '\n';
    for (const JournalStep& s : d.pending) {
      out += "      - {start_ns: " + std::to_string(s.start_ns) + ", state: ";
      appendState(out, s.state);
      out += "}\n";
    }
  }
  return out;
}

Journal parseJournal(const std::string& text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    fail(source, std::string("not valid YAML: ") + e.what());
  }
  if (!root.IsMap() || !root["fleetmpc-journal"]) {
    fail(source, "not a fleetmpc journal (no 'fleetmpc-journal: " +
                     std::to_string(kJournalVersion) + "' line)");
  }
  const long version = readScalar<long>(root["fleetmpc-journal"], source, "fleetmpc-journal");
  if (version != kJournalVersion) {
    fail(source, "version " + std::to_string(version) + ", this fleetmpc reads version " +
                     std::to_string(kJournalVersion));
  }
  for (const auto& kv : root) {
    const std::string k = kv.first.as<std::string>();
    if (k != "fleetmpc-journal" && k != "drones") fail(source, k + ": unknown key");
  }
  const YAML::Node ds = root["drones"];
  if (!ds || !ds.IsSequence()) fail(source, "drones: missing or not a list");
  Journal j;
  std::set<int> ids;
  for (std::size_t i = 0; i < ds.size(); ++i) {
    const std::string p = "drones[" + std::to_string(i) + "]";
    const YAML::Node d = ds[i];
    if (!d.IsMap()) fail(source, p + ": not a map");
    for (const auto& kv : d) {
      const std::string k = kv.first.as<std::string>();
      if (k != "id" && k != "target" && k != "pending") fail(source, p + "." + k + ": unknown key");
    }
    JournalDrone jd;
    const long id = readScalar<long>(d["id"], source, p + ".id");
    if (id < 0 || id > INT_MAX) fail(source, p + ".id: out of range");
    jd.id = static_cast<int>(id);
    if (!ids.insert(jd.id).second) fail(source, p + ".id: drone " + std::to_string(id) + " twice");
    if (d["target"]) {
      jd.has_target = true;
      jd.target = readState(d["target"], source, p + ".target");
    }
    const YAML::Node ps = d["pending"];
    if (!ps || !ps.IsSequence()) fail(source, p + ".pending: missing or not a list");
    if (ps.size() > static_cast<std::size_t>(kMaxMissionSteps)) {
      fail(source, p + ".pending: more than " + std::to_string(kMaxMissionSteps) + " steps");
    }
    for (std::size_t k = 0; k < ps.size(); ++k) {
      const std::string sp = p + ".pending[" + std::to_string(k) + "]";
      if (!ps[k].IsMap()) fail(source, sp + ": not a map");
      JournalStep s;
      s.start_ns = readScalar<int64_t>(ps[k]["start_ns"], source, sp + ".start_ns");
      s.state = readState(ps[k]["state"], source, sp + ".state");
      if (!jd.pending.empty() && s.start_ns < jd.pending.back().start_ns) {
        fail(source, sp + ".start_ns: before the step ahead of it");
      }
      jd.pending.push_back(s);
    }
    j.drones.push_back(jd);
  }
  return j;
}

bool loadJournal(const std::string& path, Journal* out) {
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    if (ec) fail(path, "cannot check the file: " + ec.message());
    return false;
  }
  if (fs::is_directory(path, ec)) fail(path, "a folder, not a journal file");
  std::ifstream in(path);
  if (!in) fail(path, std::string("cannot open: ") + std::strerror(errno));
  std::stringstream ss;
  ss << in.rdbuf();
  if (in.bad()) fail(path, "read error");
  if (ss.str().empty()) fail(path, "empty file (not a fleetmpc journal)");
  *out = parseJournal(ss.str(), path);
  return true;
}

bool writeFileAtomically(const std::string& path, const std::string& text, std::string* error) {
  const fs::path target(path);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) {
    *error = "cannot create the folder " + dir.string() + ": " + ec.message();
    return false;
  }
  const std::string tmp = path + ".tmp";
  auto sys = [&](const char* what) {
    *error = std::string(what) + ": " + std::strerror(errno);
    return false;
  };
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return sys(("open " + tmp).c_str());
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      sys(("write " + tmp).c_str());
      ::close(fd);
      return false;
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) {
    sys(("fsync " + tmp).c_str());
    ::close(fd);
    return false;
  }
  if (::close(fd) != 0) return sys(("close " + tmp).c_str());
  if (::rename(tmp.c_str(), path.c_str()) != 0) return sys(("rename to " + path).c_str());
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) return sys(("open folder " + dir.string()).c_str());
  const bool synced = ::fsync(dfd) == 0;
  if (!synced) sys(("fsync folder " + dir.string()).c_str());
  ::close(dfd);
  return synced;
}

std::string defaultJournalPath(int domain_id, int manager_id) {
  fs::path base;
  const char* xdg = std::getenv("XDG_STATE_HOME");
  const char* home = std::getenv("HOME");
  if (xdg && *xdg) {
    base = xdg;
  } else if (home && *home) {
    base = fs::path(home) / ".local" / "state";
  } else {
    throw ConfigError(
        "journal: neither XDG_STATE_HOME nor HOME is set: give serve --journal PATH or "
        "--no-journal");
  }
  return (base / "fleetmpc" /
          ("manager-" + std::to_string(domain_id) + "-" + std::to_string(manager_id) + ".journal"))
      .string();
}

JournalResume resumeJournal(const Journal& j, const std::vector<int>& configured_ids,
                            int64_t now_ns) {
  JournalResume r;
  for (const JournalDrone& d : j.drones) {
    if (std::find(configured_ids.begin(), configured_ids.end(), d.id) == configured_ids.end()) {
      r.warnings.push_back("drone " + std::to_string(d.id) +
                           " is not in the fleet configuration: its journal entry (" +
                           (d.has_target ? "a target, " : "no target, ") +
                           std::to_string(d.pending.size()) + " scheduled steps) is dropped");
      continue;
    }
    JournalDrone out = d;
    out.pending.clear();
    for (const JournalStep& s : d.pending) {
      if (now_ns != INT64_MIN && s.start_ns <= now_ns) {
        out.target = s.state;  // due: the latest due one is the current target
        out.has_target = true;
      } else {
        out.pending.push_back(s);
      }
    }
    if (!out.has_target && out.pending.empty()) continue;
    r.targets += out.has_target ? 1 : 0;
    r.steps += static_cast<int>(out.pending.size());
    r.journal.drones.push_back(out);
  }
  return r;
}

Journal JournalSnapshot::toJournal() const {
  Journal j;
  for (int i = 0; i < n; ++i) {
    const Drone& d = drones[i];
    JournalDrone jd;
    jd.id = d.id;
    jd.has_target = d.has_target;
    jd.target = d.target;
    jd.pending.assign(d.pending.begin(), d.pending.begin() + d.n_pending);
    j.drones.push_back(jd);
  }
  return j;
}

JournalWriter::JournalWriter(std::string path)
    : path_(std::move(path)),
      shared_(std::make_unique<JournalSnapshot>()),
      own_(std::make_unique<JournalSnapshot>()) {
  thread_ = std::thread([this] { loop(); });
}

JournalWriter::~JournalWriter() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_one();
  thread_.join();
}

uint64_t JournalWriter::submit(const JournalSnapshot& s) {
  uint64_t gen = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    *shared_ = s;
    gen = ++submitted_gen_;
  }
  cv_.notify_one();
  return gen;
}

void JournalWriter::loop() {
  uint64_t written = 0;
  for (;;) {
    uint64_t gen = 0;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [&] { return stop_ || submitted_gen_ > written; });
      if (submitted_gen_ == written) return;  // stop, nothing left to write
      std::swap(shared_, own_);
      gen = submitted_gen_;
    }
    std::string error;
    if (writeFileAtomically(path_, formatJournal(own_->toJournal()), &error)) {
      ok_gen_.store(gen);
    } else {
      std::fprintf(stderr, "[serve] journal %s: write failed: %s\n", path_.c_str(), error.c_str());
    }
    done_gen_.store(gen);
    written = gen;
  }
}

}  // namespace fleetmpc::service
