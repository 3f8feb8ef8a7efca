// The rotation platform's Modbus register map (docs/protocols.md#rotation-platform):
// encoding and decoding only, no I/O, so that it can be tested and fuzzed on its own.
//
//   RegisterMap map;                               // the defaults
//   auto regs = EncodeAttitude({30, -20, 90}, map);  // holding registers 0..5
//   PlatformState st = DecodeState(input_regs, map);  // input registers 0..7
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>

#include "calib/model.h"
#include "common/result.h"

namespace tensorcal::drivers::platform {

using calib::Vec3;

struct RegisterMap {
  int unit_id = 1;                 // Modbus slave / unit id
  int target_base = 0;             // holding registers: roll, pitch, yaw (2 each)
  int command_register = 6;        // holding register: 1 move, 2 stop, 3 home
  int actual_base = 0;             // input registers: roll, pitch, yaw (2 each)
  int status_register = 6;         // input register: bit0 moving, bit1 in position,
                                   // bit2 fault, bit3 homed
  int fault_register = 7;          // input register: fault code
  bool high_word_first = true;     // word order of the 32-bit values
  double units_per_degree = 1000;  // int32 counts per degree (millidegrees)

  bool IsValid(std::string* error) const;
  // The input registers to read to see everything: [first, first + count).
  int InputFirst() const;
  int InputCount() const;
};

enum class Command : uint16_t { kMove = 1, kStop = 2, kHome = 3 };

struct PlatformState {
  Vec3 attitude_deg = Vec3::Zero();  // actual roll, pitch, yaw
  bool moving = false;
  bool in_position = false;
  bool fault = false;
  bool homed = false;
  uint16_t fault_code = 0;
};

// Holding registers target_base .. target_base+5 for an attitude (degrees).
// Fails for angles the int32 registers cannot hold.
Result<std::array<uint16_t, 6>> EncodeAttitude(const Vec3& deg, const RegisterMap& map);
// Three int32 values from six registers.
Vec3 DecodeAttitude(std::span<const uint16_t, 6> regs, const RegisterMap& map);
// The state from the input registers [InputFirst(), InputFirst() + InputCount()).
PlatformState DecodeState(std::span<const uint16_t> input, const RegisterMap& map);
// The input registers for a state (what the simulated platform serves).
void EncodeState(const PlatformState& s, const RegisterMap& map,
                 std::span<uint16_t> input);

}  // namespace tensorcal::drivers::platform
