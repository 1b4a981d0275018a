#include "at_protocol.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace fleetmpc::bridge {
namespace {

float clampAxis(double v) {
  if (!std::isfinite(v)) return 0.0f;
  return static_cast<float>(std::clamp(v, -1.0, 1.0));
}

}  // namespace

int32_t atFloat(float v) {
  int32_t i = 0;
  static_assert(sizeof i == sizeof v, "IEEE-754 single precision is 32 bits");
  std::memcpy(&i, &v, sizeof i);
  return i;
}

ArdroneAxes ardroneAxes(const Vec4& u) {
  ArdroneAxes a;
  // + 0.0f: a zero input is +0 (bits 0, sent "0"), never -0 (sent "-2147483648").
  a.pitch = -clampAxis(u[0]) + 0.0f;
  a.roll = -clampAxis(u[1]) + 0.0f;
  a.gaz = clampAxis(u[2]) + 0.0f;
  a.yaw = -clampAxis(u[3]) + 0.0f;
  return a;
}

Vec4 modelInputs(const ArdroneAxes& a) {
  return Vec4(-a.pitch + 0.0, -a.roll + 0.0, a.gaz + 0.0, -a.yaw + 0.0);
}

std::string AtEncoder::pcmd(bool progressive, const ArdroneAxes& a) {
  ++seq_;
  if (!progressive) return "AT*PCMD=" + std::to_string(seq_) + ",0,0,0,0,0\r";
  return "AT*PCMD=" + std::to_string(seq_) + ",1," + std::to_string(atFloat(a.roll)) + "," +
         std::to_string(atFloat(a.pitch)) + "," + std::to_string(atFloat(a.gaz)) + "," +
         std::to_string(atFloat(a.yaw)) + "\r";
}

std::string AtEncoder::ref(int32_t argument) {
  return "AT*REF=" + std::to_string(++seq_) + "," + std::to_string(argument) + "\r";
}

std::string AtEncoder::comwdg() {
  return "AT*COMWDG=" + std::to_string(++seq_) + "\r";
}

std::string AtEncoder::config(const std::string& key, const std::string& value) {
  return "AT*CONFIG=" + std::to_string(++seq_) + ",\"" + key + "\",\"" + value + "\"\r";
}

std::string AtEncoder::ftrim() {
  return "AT*FTRIM=" + std::to_string(++seq_) + "\r";
}

}  // namespace fleetmpc::bridge
