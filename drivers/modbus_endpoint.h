// "tcp://HOST:PORT" or "rtu:/dev/ttyX" to a libmodbus context, for every Modbus
// driver (platform, magnetometer, simulated platform).
#pragma once

#include <modbus/modbus.h>

#include <cerrno>
#include <cstdlib>
#include <string>

#include "common/result.h"

namespace tensorcal::drivers {

struct SerialLine {
  int baud = 19200;
  char parity = 'N';
  int data_bits = 8;
  int stop_bits = 1;
};

inline bool IsModbusEndpoint(const std::string& e) {
  return e.rfind("tcp://", 0) == 0 || e.rfind("rtu:", 0) == 0;
}

// A new (unconnected) context; the caller owns it (modbus_free). TCP without a
// port means 502.
inline Result<modbus_t*> NewModbusContext(const std::string& endpoint,
                                          const SerialLine& line = {}) {
  modbus_t* ctx = nullptr;
  if (endpoint.rfind("tcp://", 0) == 0) {
    const std::string hp = endpoint.substr(6);
    const size_t colon = hp.rfind(':');
    const int port = colon == std::string::npos ? 502 : std::atoi(hp.c_str() + colon + 1);
    if (port < 0 || port > 65535 ||
        (colon != std::string::npos && colon + 1 == hp.size())) {
      return Error(endpoint + ": bad port");
    }
    ctx = modbus_new_tcp(hp.substr(0, colon).c_str(), port);
  } else if (endpoint.rfind("rtu:", 0) == 0) {
    ctx = modbus_new_rtu(endpoint.substr(4).c_str(), line.baud, line.parity,
                         line.data_bits, line.stop_bits);
  } else {
    return Error("endpoint must be tcp://HOST:PORT or rtu:/dev/ttyX, not '" + endpoint +
                 "'");
  }
  if (!ctx) return Error(endpoint + ": " + modbus_strerror(errno));
  return ctx;
}

}  // namespace tensorcal::drivers
