#include "tello.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

namespace fleetmpc::bridge {
namespace {

int scaled(double v) {
  if (!std::isfinite(v)) return 0;
  return static_cast<int>(std::lround(std::clamp(v, -1.0, 1.0) * 100.0));
}

bool parseInt(const std::string& s, int* v) {
  if (s.empty() || s.size() > 11) return false;
  errno = 0;
  char* end = nullptr;
  const long x = std::strtol(s.c_str(), &end, 10);
  if (errno != 0 || end != s.c_str() + s.size() || x < -1000000000L || x > 1000000000L)
    return false;
  *v = static_cast<int>(x);
  return true;
}

}  // namespace

TelloRc telloRc(const Vec4& u) {
  TelloRc rc;
  rc.a = -scaled(u[1]);
  rc.b = scaled(u[0]);
  rc.c = scaled(u[2]);
  rc.d = -scaled(u[3]);
  return rc;
}

Vec4 modelInputs(const TelloRc& rc) {
  return Vec4(rc.b / 100.0, -rc.a / 100.0, rc.c / 100.0, -rc.d / 100.0);
}

std::string telloRcCommand(const TelloRc& rc) {
  return "rc " + std::to_string(rc.a) + " " + std::to_string(rc.b) + " " + std::to_string(rc.c) +
         " " + std::to_string(rc.d);
}

bool parseTelloRc(const std::string& text, TelloRc* rc, std::string* error) {
  std::istringstream in(text);
  std::string word, rest;
  std::string v[4];
  in >> word >> v[0] >> v[1] >> v[2] >> v[3];
  if (word != "rc" || !in || (in >> rest)) {
    if (error) *error = "tello rc: '" + text + "' is not 'rc a b c d'";
    return false;
  }
  int x[4];
  for (int i = 0; i < 4; ++i) {
    if (!parseInt(v[i], &x[i]) || x[i] < -100 || x[i] > 100) {
      if (error) *error = "tello rc: '" + v[i] + "' is not an integer in [-100, 100]";
      return false;
    }
  }
  *rc = {x[0], x[1], x[2], x[3]};
  return true;
}

bool parseTelloState(const std::string& text, TelloState* out, std::string* error) {
  struct Field {
    const char* key;
    int TelloState::*member;
    bool seen;
  };
  Field fields[] = {
      {"pitch", &TelloState::pitch_deg, false}, {"roll", &TelloState::roll_deg, false},
      {"yaw", &TelloState::yaw_deg, false},     {"vgx", &TelloState::vgx, false},
      {"vgy", &TelloState::vgy, false},         {"vgz", &TelloState::vgz, false},
      {"tof", &TelloState::tof_cm, false},      {"h", &TelloState::h_cm, false},
      {"bat", &TelloState::battery_pct, false}, {"time", &TelloState::motor_time_s, false}};
  TelloState s;
  std::string body = text;
  while (!body.empty() && (body.back() == '\n' || body.back() == '\r')) body.pop_back();
  std::size_t at = 0;
  while (at < body.size()) {
    std::size_t end = body.find(';', at);
    if (end == std::string::npos) end = body.size();
    const std::string pair = body.substr(at, end - at);
    at = end + 1;
    if (pair.empty()) continue;
    const std::size_t colon = pair.find(':');
    if (colon == std::string::npos) {
      if (error) *error = "tello state: '" + pair + "' is not key:value";
      return false;
    }
    const std::string key = pair.substr(0, colon), value = pair.substr(colon + 1);
    for (Field& f : fields) {
      if (key != f.key) continue;
      if (f.seen) {
        if (error) *error = "tello state: " + key + ": given twice";
        return false;
      }
      if (!parseInt(value, &(s.*f.member))) {
        if (error) *error = "tello state: " + key + ": '" + value + "' is not an integer";
        return false;
      }
      f.seen = true;
    }
  }
  for (const Field& f : fields) {
    if (!f.seen) {
      if (error) *error = std::string("tello state: ") + f.key + ": missing";
      return false;
    }
  }
  *out = s;
  return true;
}

TelloMotorWatch::Verdict TelloMotorWatch::update(const TelloState& s, int64_t now_ns) {
  if (!has_) {
    // Standing still is judged from the first sample on; running needs a tick seen.
    has_ = true;
    motor_time_s_ = s.motor_time_s;
    changed_ns_ = now_ns;
    return Verdict::kUnsure;
  }
  if (s.motor_time_s != motor_time_s_) {
    motor_time_s_ = s.motor_time_s;
    changed_ns_ = now_ns;
    ticked_ = true;
  }
  const bool still = now_ns - changed_ns_ >= static_cast<int64_t>(kStillS * 1e9);
  if (still && s.h_cm <= 0) return Verdict::kStopped;
  if (!still && ticked_ && s.h_cm > 0) return Verdict::kRunning;
  return Verdict::kUnsure;
}

}  // namespace fleetmpc::bridge
