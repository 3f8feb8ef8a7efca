// The magnetometer over Modbus, where an instrument offers it: the field as a
// float32 or a scaled int32 in input registers, polled at the instrument's rate,
// with the same quality filter and timestamps as the serial backend.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>

#include "drivers/tmi/tmi.h"

namespace tensorcal::drivers::tmi {

struct ModbusTmiOptions {
  std::string endpoint = "tcp://127.0.0.1:1503";  // or rtu:/dev/ttyX (19200 8N1)
  int unit_id = 1;
  int field_register = 0;  // input registers field_register, +1
  bool float32 = true;     // false: int32 counts × nt_per_count
  bool high_word_first = true;
  double nt_per_count = 0.001;
  int quality_register = -1;  // input register with a 0-99 quality; -1: none
  int min_quality = 0;
  double rate_hz = 2;  // polls per second
  int response_timeout_ms = 500;
  double min_field_nT = 15000, max_field_nT = 120000;

  bool IsValid(std::string* error) const;
};

// The field from the two registers as read (nullopt: not a finite number).
std::optional<double> DecodeField(std::span<const uint16_t, 2> regs,
                                  const ModbusTmiOptions& o);

Result<std::unique_ptr<TmiSource>> OpenModbusTmi(const ModbusTmiOptions& options);

}  // namespace tensorcal::drivers::tmi
