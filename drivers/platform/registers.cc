// The rotation platform's Modbus register map.
#include "drivers/platform/registers.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tensorcal::drivers::platform {
namespace {

void Put32(int32_t v, bool high_first, uint16_t* out) {
  const auto u = static_cast<uint32_t>(v);
  const auto hi = static_cast<uint16_t>(u >> 16), lo = static_cast<uint16_t>(u & 0xffff);
  out[0] = high_first ? hi : lo;
  out[1] = high_first ? lo : hi;
}

int32_t Get32(const uint16_t* in, bool high_first) {
  const uint32_t hi = high_first ? in[0] : in[1], lo = high_first ? in[1] : in[0];
  return static_cast<int32_t>((hi << 16) | lo);
}

}  // namespace

bool RegisterMap::IsValid(std::string* error) const {
  auto bad = [error](const std::string& m) {
    *error = m;
    return false;
  };
  if (unit_id < 0 || unit_id > 247) return bad("unit_id must be 0..247");
  for (int r :
       {target_base, command_register, actual_base, status_register, fault_register}) {
    if (r < 0 || r > 65535 - 6) return bad("register addresses must be 0..65529");
  }
  if (command_register >= target_base && command_register < target_base + 6) {
    return bad("command_register overlaps the target registers");
  }
  for (int r : {status_register, fault_register}) {
    if (r >= actual_base && r < actual_base + 6) {
      return bad("status/fault registers overlap the actual-angle registers");
    }
  }
  if (InputCount() > 125)
    return bad("the input registers span more than one Modbus read (125)");
  if (!(units_per_degree > 0)) return bad("units_per_degree must be > 0");
  return true;
}

int RegisterMap::InputFirst() const {
  return std::min({actual_base, status_register, fault_register});
}

int RegisterMap::InputCount() const {
  return std::max({actual_base + 6, status_register + 1, fault_register + 1}) -
         InputFirst();
}

Result<std::array<uint16_t, 6>> EncodeAttitude(const Vec3& deg, const RegisterMap& map) {
  std::array<uint16_t, 6> out{};
  for (int a = 0; a < 3; ++a) {
    const double counts = std::round(deg[a] * map.units_per_degree);
    if (!std::isfinite(counts) || counts > std::numeric_limits<int32_t>::max() ||
        counts < std::numeric_limits<int32_t>::min()) {
      return Error("angle " + std::to_string(deg[a]) +
                   "° does not fit the int32 registers");
    }
    Put32(static_cast<int32_t>(counts), map.high_word_first, &out[2 * a]);
  }
  return out;
}

Vec3 DecodeAttitude(std::span<const uint16_t, 6> regs, const RegisterMap& map) {
  Vec3 v;
  for (int a = 0; a < 3; ++a)
    v[a] = Get32(&regs[2 * a], map.high_word_first) / map.units_per_degree;
  return v;
}

PlatformState DecodeState(std::span<const uint16_t> input, const RegisterMap& map) {
  PlatformState s;
  const int first = map.InputFirst();
  auto at = [&](int reg) -> uint16_t {
    const int i = reg - first;
    return i >= 0 && i < static_cast<int>(input.size()) ? input[i] : 0;
  };
  std::array<uint16_t, 6> a{};
  for (int k = 0; k < 6; ++k) a[k] = at(map.actual_base + k);
  s.attitude_deg = DecodeAttitude(a, map);
  const uint16_t st = at(map.status_register);
  s.moving = st & 1;
  s.in_position = st & 2;
  s.fault = st & 4;
  s.homed = st & 8;
  s.fault_code = at(map.fault_register);
  return s;
}

void EncodeState(const PlatformState& s, const RegisterMap& map,
                 std::span<uint16_t> input) {
  const int first = map.InputFirst();
  auto set = [&](int reg, uint16_t v) {
    const int i = reg - first;
    if (i >= 0 && i < static_cast<int>(input.size())) input[i] = v;
  };
  const auto regs = EncodeAttitude(s.attitude_deg, map);
  for (int k = 0; k < 6; ++k) set(map.actual_base + k, regs ? (*regs)[k] : 0);
  set(map.status_register,
      static_cast<uint16_t>((s.moving ? 1 : 0) | (s.in_position ? 2 : 0) |
                            (s.fault ? 4 : 0) | (s.homed ? 8 : 0)));
  set(map.fault_register, s.fault_code);
}

}  // namespace tensorcal::drivers::platform
