// The magnetometer over Modbus.
#include "drivers/tmi/modbus_tmi.h"

#include <modbus/modbus.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <thread>
#include <vector>

#include "drivers/modbus_endpoint.h"

namespace tensorcal::drivers::tmi {
namespace {

class ModbusTmi final : public TmiSource {
 public:
  ModbusTmi(modbus_t* ctx, ModbusTmiOptions o) : ctx_(ctx), o_(std::move(o)) {
    first_ = o_.quality_register >= 0 ? std::min(o_.field_register, o_.quality_register)
                                      : o_.field_register;
    const int last = std::max(o_.field_register + 1, o_.quality_register);
    count_ = last - first_ + 1;
  }
  ~ModbusTmi() override {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }

  Status Poll(int timeout_ms, std::vector<TmiReading>* out) override {
    const auto now = std::chrono::steady_clock::now();
    const auto period = std::chrono::duration<double>(1.0 / o_.rate_hz);
    if (now < next_) {
      std::this_thread::sleep_for(
          std::min(std::chrono::duration<double>(next_ - now),
                   std::chrono::duration<double>(timeout_ms / 1000.0)));
      if (std::chrono::steady_clock::now() < next_) return Status::Ok();
    }
    next_ = std::max(
        next_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period),
        now);
    std::vector<uint16_t> regs(count_);
    if (!connected_) {
      if (modbus_connect(ctx_) != 0)
        return Error(name() + ": cannot connect: " + modbus_strerror(errno));
      connected_ = true;
    }
    if (modbus_read_input_registers(ctx_, first_, count_, regs.data()) != count_) {
      const std::string why = modbus_strerror(errno);
      modbus_close(ctx_);
      connected_ = false;
      return Error(name() + ": reading input registers " + std::to_string(first_) + "-" +
                   std::to_string(first_ + count_ - 1) + ": " + why);
    }
    const Timestamp at = Timestamp::Now();
    ++counters_.lines;
    const std::array<uint16_t, 2> f = {regs[o_.field_register - first_],
                                       regs[o_.field_register + 1 - first_]};
    const std::optional<double> field = DecodeField(f, o_);
    if (!field || *field < o_.min_field_nT || *field > o_.max_field_nT) {
      ++counters_.garbage;
      char why[96];
      std::snprintf(why, sizeof why, "field %.3f nT outside %.0f..%.0f nT",
                    field.value_or(0), o_.min_field_nT, o_.max_field_nT);
      Reject(at, f, field ? why : "field is not a finite number");
      return Status::Ok();
    }
    const int q = o_.quality_register >= 0 ? regs[o_.quality_register - first_] : -1;
    if (q >= 0 && q < o_.min_quality) {
      ++counters_.low_quality;
      Reject(at, f,
             "quality " + std::to_string(q) + " below " + std::to_string(o_.min_quality));
      return Status::Ok();
    }
    ++counters_.readings;
    out->push_back({*field, q, std::nullopt, at, ""});
    return Status::Ok();
  }
  const TmiCounters& counters() const override { return counters_; }
  std::string name() const override { return "tmi modbus " + o_.endpoint; }
  void TakeRejected(std::vector<TmiRejected>* out) override { rejected_.MoveTo(out); }

 private:
  // What was read, as the registers' words: "registers 10-11: 0x7fc0 0x0000".
  void Reject(const Timestamp& at, const std::array<uint16_t, 2>& f, std::string why) {
    char what[64];
    std::snprintf(what, sizeof what, "registers %d-%d: 0x%04x 0x%04x", o_.field_register,
                  o_.field_register + 1, f[0], f[1]);
    rejected_.Add({at, what, std::move(why)});
  }
  RejectedHold rejected_;
  modbus_t* ctx_;
  ModbusTmiOptions o_;
  int first_ = 0, count_ = 2;
  bool connected_ = true;  // OpenModbusTmi connects; a failed read reconnects
  std::chrono::steady_clock::time_point next_ = std::chrono::steady_clock::now();
  TmiCounters counters_;
};

}  // namespace

bool ModbusTmiOptions::IsValid(std::string* error) const {
  if (!IsModbusEndpoint(endpoint)) {
    *error = "endpoint must be tcp://HOST:PORT or rtu:/dev/ttyX";
    return false;
  }
  if (field_register < 0 || field_register > 65534 || quality_register > 65535 ||
      (quality_register >= 0 && std::abs(quality_register - field_register) > 100)) {
    *error = "the field and quality registers must be within one read (100 registers)";
    return false;
  }
  if (quality_register == field_register || quality_register == field_register + 1) {
    *error = "quality_register overlaps the field's two registers";
    return false;
  }
  if (!(rate_hz > 0 && rate_hz <= 100) || !(nt_per_count > 0)) {
    *error = "rate_hz must be within (0, 100] and nt_per_count > 0";
    return false;
  }
  return true;
}

std::optional<double> DecodeField(std::span<const uint16_t, 2> r,
                                  const ModbusTmiOptions& o) {
  const uint32_t hi = o.high_word_first ? r[0] : r[1],
                 lo = o.high_word_first ? r[1] : r[0];
  const uint32_t u = (hi << 16) | lo;
  double v;
  if (o.float32) {
    float f;
    std::memcpy(&f, &u, 4);
    v = f;
  } else {
    v = static_cast<int32_t>(u) * o.nt_per_count;
  }
  if (!std::isfinite(v)) return std::nullopt;
  return v;
}

Result<std::unique_ptr<TmiSource>> OpenModbusTmi(const ModbusTmiOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error("tmi modbus " + o.endpoint + ": " + why);
  Result<modbus_t*> made = NewModbusContext(o.endpoint);
  if (!made) return Error("tmi modbus " + made.error());
  modbus_t* ctx = *made;
  modbus_set_slave(ctx, o.unit_id);
  modbus_set_response_timeout(ctx, o.response_timeout_ms / 1000,
                              static_cast<uint32_t>(o.response_timeout_ms % 1000) * 1000);
  if (modbus_connect(ctx) != 0) {
    const std::string err = modbus_strerror(errno);
    modbus_free(ctx);
    return Error("tmi modbus " + o.endpoint + ": cannot connect: " + err);
  }
  auto src = std::make_unique<ModbusTmi>(ctx, o);
  return std::unique_ptr<TmiSource>(std::move(src));
}

}  // namespace tensorcal::drivers::tmi
