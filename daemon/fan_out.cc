// FanOut: every line to every output.
#include "daemon/fan_out.h"

namespace tensorcal::daemon {

void FanOut::Publish(std::span<const Line> lines) {
  if (lines.empty()) return;
  for (const std::unique_ptr<Sink>& s : sinks_) s->Publish(lines);
}

void FanOut::Publish(LineClass cls, int64_t utc_ns, const std::string& json) {
  const Line l{cls, utc_ns, json};
  Publish(std::span<const Line>(&l, 1));
}

void FanOut::SetCalibration(const std::string& id, const std::string& json) {
  for (const std::unique_ptr<Sink>& s : sinks_) s->SetCalibration(id, json);
}

}  // namespace tensorcal::daemon
