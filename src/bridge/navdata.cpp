#include "navdata.hpp"

#include <cstdio>
#include <cstring>

namespace fleetmpc::bridge {
namespace {

uint32_t u32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 |
         static_cast<uint32_t>(p[2]) << 16 | static_cast<uint32_t>(p[3]) << 24;
}
uint16_t u16(const uint8_t* p) {
  return static_cast<uint16_t>(p[0] | p[1] << 8);
}
float f32(const uint8_t* p) {
  const uint32_t b = u32(p);
  float f = 0;
  std::memcpy(&f, &b, sizeof f);
  return f;
}

bool fail(std::string* error, const char* fmt, unsigned long a = 0, unsigned long b = 0,
          unsigned long c = 0) {
  if (error) {
    char text[160];
    std::snprintf(text, sizeof text, fmt, a, b, c);
    *error = std::string("navdata: ") + text;
  }
  return false;
}

}  // namespace

uint32_t navdataChecksum(const uint8_t* data, std::size_t size) {
  uint32_t sum = 0;
  for (std::size_t i = 0; i < size; ++i) sum += data[i];
  return sum;
}

bool parseNavdata(const uint8_t* data, std::size_t size, Navdata* out, std::string* error) {
  constexpr std::size_t kHeader = 16, kOptionHeader = 4;
  if (size < kHeader)
    return fail(error, "%lu bytes, shorter than the 16-byte header (truncated)", size);
  Navdata n;
  n.header = u32(data);
  if (n.header != kNavdataHeader && n.header != kNavdataHeaderAlt)
    return fail(error, "header 0x%08lx is not 0x55667788 or 0x55667789 (not navdata)", n.header);
  n.state = u32(data + 4);
  n.sequence = u32(data + 8);
  n.vision_flag = u32(data + 12);
  std::size_t at = kHeader;
  bool checked = false;
  while (at < size) {
    if (size - at < kOptionHeader)
      return fail(error, "%lu bytes left at offset %lu, less than an option header (truncated)",
                  size - at, at);
    const uint16_t tag = u16(data + at), len = u16(data + at + 2);
    if (len < kOptionHeader)
      return fail(error, "option tag %lu at offset %lu has size %lu, below its 4-byte header", tag,
                  at, len);
    if (len > size - at)
      return fail(error, "option tag %lu at offset %lu claims %lu bytes past the end (truncated)",
                  tag, at, len);
    const uint8_t* p = data + at + kOptionHeader;
    if (tag == kNavdataChecksumTag) {
      if (len < kOptionHeader + 4)
        return fail(error, "checksum option at offset %lu has size %lu, needs 8", at, len);
      n.checksum = u32(p);
      const uint32_t sum = navdataChecksum(data, at);
      if (sum != n.checksum)
        return fail(error, "checksum 0x%08lx does not match the bytes' sum 0x%08lx (corrupt)",
                    n.checksum, sum);
      checked = true;
      at += len;
      break;  // the checksum option is the last one
    }
    if (tag == kNavdataDemoTag) {
      if (len - kOptionHeader < kNavdataDemoMinPayload)
        return fail(error, "demo option at offset %lu has size %lu, needs at least %lu", at, len,
                    kOptionHeader + kNavdataDemoMinPayload);
      n.has_demo = true;
      n.ctrl_state = u32(p);
      n.battery_pct = u32(p + 4);
      // milli-degrees, mm and mm/s on the wire
      n.theta_deg = f32(p + 8) * 1e-3;
      n.phi_deg = f32(p + 12) * 1e-3;
      n.psi_deg = f32(p + 16) * 1e-3;
      n.altitude_m = static_cast<int32_t>(u32(p + 20)) * 1e-3;
      n.vx = f32(p + 24) * 1e-3;
      n.vy = f32(p + 28) * 1e-3;
      n.vz = f32(p + 32) * 1e-3;
    }
    at += len;  // other options: skipped by their size
  }
  if (!checked) return fail(error, "no checksum option in %lu bytes (truncated)", size);
  *out = n;
  return true;
}

}  // namespace fleetmpc::bridge
