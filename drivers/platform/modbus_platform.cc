// The rotation platform over Modbus TCP or RTU (libmodbus).
#include <modbus/modbus.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>
#include <vector>

#include "drivers/modbus_endpoint.h"
#include "drivers/platform/platform.h"

namespace tensorcal::drivers::platform {
namespace {

std::string Span(const char* what, int first, int count) {
  return std::string(what) + " " + std::to_string(first) +
         (count > 1 ? "-" + std::to_string(first + count - 1) : "");
}

bool IsException(int e) { return e > MODBUS_ENOBASE && e < MODBUS_ENOBASE + 20; }

class ModbusPlatform final : public Platform {
 public:
  ModbusPlatform(modbus_t* ctx, PlatformOptions o) : ctx_(ctx), o_(std::move(o)) {}
  ~ModbusPlatform() override {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }

  Status MoveTo(const Vec3& deg) override {
    Result<std::array<uint16_t, 6>> regs = EncodeAttitude(deg, o_.map);
    if (!regs) return Error(name() + ": " + regs.error());
    if (Status s = Do(Span("writing holding registers", o_.map.target_base, 6),
                      [&] {
                        return modbus_write_registers(ctx_, o_.map.target_base, 6,
                                                      regs->data());
                      });
        !s) {
      return s;
    }
    target_ = deg;
    return Command(Command::kMove);
  }
  Status Stop() override { return Command(Command::kStop); }
  Status Home() override {
    target_ = Vec3::Zero();
    return Command(Command::kHome);
  }

  Result<PlatformState> Read() override {
    std::vector<uint16_t> in(o_.map.InputCount());
    const Status s = Do(
        Span("reading input registers", o_.map.InputFirst(), o_.map.InputCount()), [&] {
          return modbus_read_input_registers(ctx_, o_.map.InputFirst(),
                                             o_.map.InputCount(), in.data());
        });
    if (!s) return Error(s.error());
    return DecodeState(in, o_.map);
  }

  Result<PlatformState> WaitInPosition(int timeout_ms) override {
    const auto end =
        std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    PlatformState last;
    for (;;) {
      Result<PlatformState> st = Read();
      if (!st) return st;
      last = *st;
      if (last.fault) {
        return Error(name() + ": fault code " + std::to_string(last.fault_code) +
                     " (input register " + std::to_string(o_.map.fault_register) + ")");
      }
      if (last.in_position && !last.moving &&
          (last.attitude_deg - target_).cwiseAbs().maxCoeff() <= o_.tolerance_deg) {
        return last;
      }
      if (std::chrono::steady_clock::now() >= end) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(o_.poll_ms));
    }
    char buf[256];
    std::snprintf(
        buf, sizeof buf,
        ": did not reach (%.3f, %.3f, %.3f)° within %.1f s; last at (%.3f, %.3f, "
        "%.3f)°, %s (input register %d)",
        target_.x(), target_.y(), target_.z(), timeout_ms / 1000.0, last.attitude_deg.x(),
        last.attitude_deg.y(), last.attitude_deg.z(),
        last.moving ? "moving" : "not moving", o_.map.status_register);
    return Error(name() + buf);
  }

  std::string name() const override { return "platform " + o_.endpoint; }

 private:
  Status Command(enum Command c) {
    return Do("writing holding register " + std::to_string(o_.map.command_register), [&] {
      return modbus_write_register(ctx_, o_.map.command_register,
                                   static_cast<uint16_t>(c));
    });
  }

  // Runs one Modbus operation with retries: a timeout or a lost connection is
  // retried after backoff (reconnecting first); an exception reply is final.
  template <typename F>
  Status Do(const std::string& what, F op) {
    int wait = o_.backoff_ms;
    std::string why;
    for (int attempt = 0; attempt <= o_.retries; ++attempt) {
      if (attempt > 0) {
        std::this_thread::sleep_for(std::chrono::milliseconds(wait));
        wait *= 2;
      }
      if (!connected_) {
        if (modbus_connect(ctx_) != 0) {
          why = std::string("cannot connect: ") + modbus_strerror(errno);
          continue;
        }
        connected_ = true;
      }
      if (op() >= 0) return Status::Ok();
      const int e = errno;
      why = modbus_strerror(e);
      if (IsException(e))
        return Error(name() + ": " + what + ": " + why + " (Modbus exception)");
      modbus_close(ctx_);  // timeouts and broken links: start over on a fresh connection
      connected_ = false;
    }
    return Error(name() + ": " + what + ": " + why + " (after " +
                 std::to_string(o_.retries + 1) + " tries)");
  }

  modbus_t* ctx_;
  PlatformOptions o_;
  bool connected_ = false;
  Vec3 target_ = Vec3::Zero();
};

}  // namespace

bool PlatformOptions::IsValid(std::string* error) const {
  if (!IsModbusEndpoint(endpoint)) {
    *error = "endpoint must be tcp://HOST:PORT or rtu:/dev/ttyX, not '" + endpoint + "'";
    return false;
  }
  if (parity != 'N' && parity != 'E' && parity != 'O') {
    *error = "parity must be N, E or O";
    return false;
  }
  if (response_timeout_ms <= 0 || retries < 0 || backoff_ms < 0 || poll_ms <= 0) {
    *error = "timeouts and intervals must be positive";
    return false;
  }
  return map.IsValid(error);
}

Result<std::unique_ptr<Platform>> OpenModbusPlatform(const PlatformOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error("platform " + o.endpoint + ": " + why);
  Result<modbus_t*> made =
      NewModbusContext(o.endpoint, {o.baud, o.parity, o.data_bits, o.stop_bits});
  if (!made) return Error("platform " + made.error());
  modbus_t* ctx = *made;
  modbus_set_slave(ctx, o.map.unit_id);
  modbus_set_response_timeout(ctx, o.response_timeout_ms / 1000,
                              static_cast<uint32_t>(o.response_timeout_ms % 1000) * 1000);
  auto p = std::make_unique<ModbusPlatform>(ctx, o);
  // Open now, so that a missing device is reported at once, by name.
  Result<PlatformState> st = p->Read();
  if (!st) return Error(st.error());
  return std::unique_ptr<Platform>(std::move(p));
}

}  // namespace tensorcal::drivers::platform
