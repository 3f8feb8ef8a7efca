// A simulated ADC card driven by the physics model.
#include "drivers/adc/sim_adc.h"

#include <chrono>
#include <cmath>
#include <optional>
#include <random>
#include <thread>

#include "drivers/adc/protocol.h"

namespace tensorcal::drivers::adc {
namespace {

constexpr double kVoltsPerC = 0.01;  // the simulated temperature sensors' output

class SimAdc final : public AdcDevice {
 public:
  explicit SimAdc(SimAdcOptions o) : o_(std::move(o)), rng_(o_.seed) {}

  Status Start() override {
    running_ = true;
    start_ = std::chrono::steady_clock::now();
    fields_offset_s_ = o_.real_time && o_.fields_origin_mono_ns
                           ? (Timestamp::Now().mono_ns - o_.fields_origin_mono_ns) / 1e9
                           : 0;
    frame_ = 0;
    return Status::Ok();
  }
  Status Stop() override {
    running_ = false;
    return Status::Ok();
  }

  Status Poll(int timeout_ms, std::vector<AdcBlock>* blocks,
              std::vector<AdcEvent>* events) override {
    if (running_ && o_.real_time && o_.unplug_at_s >= 0 && Unplugged(events)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(timeout_ms));
      return Status::Ok();
    }
    if (!running_) {
      std::this_thread::sleep_for(std::chrono::milliseconds(timeout_ms));
      return Status::Ok();
    }
    const std::optional<uint64_t> due = Due(timeout_ms);
    if (!due) return Status::Ok();
    AdcBlock b;
    b.channels = o_.adc.channels();
    b.first_frame = frame_ - lost_;  // frames received, as a driver counts them
    if (gap_) {
      b.gap_before = true;
      b.gap_reason = "unplugged";
      gap_ = false;
    }
    const uint64_t before = frame_;
    b.codes.reserve((*due - frame_) * b.channels);
    std::normal_distribution<double> g(0, 1);  // one per block: its pairs carry over
    const calib::Vec3 dir =
        calib::EarthField(1.0, o_.scenario.inclination_deg * calib::kDeg,
                          o_.scenario.declination_deg * calib::kDeg);
    std::array<double, 16> volts{};
    for (; frame_ < *due; ++frame_) {
      FrameVolts(frame_ / static_cast<double>(o_.adc.rate_hz), dir, g, &volts);
      for (int c = o_.adc.first_channel; c <= o_.adc.last_channel; ++c) {
        b.codes.push_back(protocol::VoltsToCode(volts[c], o_.adc.range_v));
      }
    }
    b.at = Timestamp::Now();
    counters_.frames += frame_ - before;
    counters_.transfers++;
    counters_.bytes += b.codes.size() * 2;
    blocks->push_back(std::move(b));
    return Status::Ok();
  }

  const AdcCounters& counters() const override { return counters_; }
  std::string name() const override { return "adc sim"; }

 private:
  // The simulated unplug (unplug_at_s, for unplug_for_s): true while the card
  // is away; its events when it goes and comes back.
  bool Unplugged(std::vector<AdcEvent>* events) {
    const double t =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    if (!unplugged_ && !replugged_ && t >= o_.unplug_at_s) {
      unplugged_ = true;
      ++counters_.unplugs;
      if (events)
        events->push_back({AdcEvent::Kind::kUnplugged,
                           "adc sim: the card is gone (simulated unplug)",
                           Timestamp::Now()});
    }
    if (unplugged_ && t >= o_.unplug_at_s + o_.unplug_for_s) {
      unplugged_ = false;
      replugged_ = true;
      gap_ = true;
      // The frames of the time away are lost, as with a real unplug.
      frame_ = static_cast<uint64_t>(t * o_.adc.rate_hz);
      lost_ = frame_ - counters_.frames;
      if (events)
        events->push_back({AdcEvent::Kind::kReconnected, "adc sim: the card is back",
                           Timestamp::Now()});
    }
    return unplugged_;
  }

  // The frame the block ends before; none (after a short sleep) when no frame
  // is due yet in real time.
  std::optional<uint64_t> Due(int timeout_ms) const {
    if (!o_.real_time)
      return frame_ + std::max<uint64_t>(
                          1, static_cast<uint64_t>(o_.adc.rate_hz * timeout_ms / 1000.0));
    const auto now = std::chrono::steady_clock::now();
    const auto due = static_cast<uint64_t>(
        std::chrono::duration<double>(now - start_).count() * o_.adc.rate_hz);
    if (due > frame_) return due;
    std::this_thread::sleep_for(std::chrono::milliseconds(std::max(1, timeout_ms / 4)));
    return std::nullopt;
  }

  // Every channel's volts at time t: the sensors' readings of the field (unit
  // direction dir) with their noise, then the heads' temperatures.
  void FrameVolts(double t, const calib::Vec3& dir, std::normal_distribution<double>& g,
                  std::array<double, 16>* out) {
    std::array<double, 16>& volts = *out;
    std::array<calib::Vec3, calib::kSensors> field;
    if (o_.fields) {
      field = o_.fields(t + fields_offset_s_);
    } else {
      field.fill(o_.attitude(t).transpose() * (sim::TotalFieldAt(o_.scenario, t) * dir));
    }
    volts.fill(0);
    const std::optional<sim::TemperatureProfile>& tp = o_.scenario.temperature;
    for (int n = 0; n < calib::kSensors; ++n) {
      const calib::Vec3 r =
          calib::Forward(tp ? calib::AtTemperature(o_.scenario.sensors[n],
                                                   tp->At(n, t) - tp->reference_C)
                            : o_.scenario.sensors[n],
                         field[n]);
      for (int a = 0; a < 3; ++a) {
        volts[3 * n + a] =
            (r[a] + o_.scenario.sensor_noise_nT * g(rng_)) / o_.nt_per_v[3 * n + a];
      }
    }
    if (tp) {
      for (int n = 0; n < calib::kSensors; ++n) volts[12 + n] = tp->At(n, t) * kVoltsPerC;
    } else {
      volts[12] = o_.temperature_c * kVoltsPerC;
    }
  }

  SimAdcOptions o_;
  std::mt19937_64 rng_;
  bool running_ = false;
  std::chrono::steady_clock::time_point start_;
  uint64_t frame_ = 0, lost_ = 0;
  double fields_offset_s_ = 0;  // Start on the fields' clock
  bool unplugged_ = false, replugged_ = false, gap_ = false;
  AdcCounters counters_;
};

}  // namespace

std::unique_ptr<AdcDevice> MakeSimAdc(const SimAdcOptions& options) {
  return std::make_unique<SimAdc>(options);
}

}  // namespace tensorcal::drivers::adc
