// ObservedPlatform: the session's platform, recorded and on the status board.
#include "daemon/observed_platform.h"

namespace tensorcal::daemon {

namespace platform = drivers::platform;

void RecordBox::Post(capture::Record r) {
  std::lock_guard<std::mutex> l(mu_);
  records_.push_back(std::move(r));
}

void RecordBox::Take(std::vector<capture::Record>* out) {
  out->clear();
  std::lock_guard<std::mutex> l(mu_);
  out->swap(records_);
}

Status ObservedPlatform::Command(const Status& s) {
  if (!s) {
    board_->Add(Counter::kDeviceErrors);
    board_->DeviceError("platform", s.error());
  }
  return s;
}

Status ObservedPlatform::MoveTo(const platform::Vec3& a) {
  return Command(real_->MoveTo(a));
}

Status ObservedPlatform::Stop() { return Command(real_->Stop()); }

Status ObservedPlatform::Home() { return Command(real_->Home()); }

Result<platform::PlatformState> ObservedPlatform::Read() {
  return Reading(real_->Read());
}

Result<platform::PlatformState> ObservedPlatform::WaitInPosition(int timeout_ms) {
  return Reading(real_->WaitInPosition(timeout_ms));
}

Result<platform::PlatformState> ObservedPlatform::Reading(
    Result<platform::PlatformState> s) {
  if (!s) {
    board_->Add(Counter::kDeviceErrors);
    board_->DeviceError("platform", s.error());
    return s;
  }
  board_->DeviceState("platform",
                      s->fault ? "fault " + std::to_string(s->fault_code) : "ok");
  capture::Record r;
  r.type = capture::RecordType::kPlatform;
  r.at = drivers::Timestamp::Now();
  r.platform = {s->attitude_deg.x(), s->attitude_deg.y(), s->attitude_deg.z(),
                static_cast<uint16_t>(s->moving | s->in_position << 1 | s->fault << 2 |
                                      s->homed << 3),
                s->fault_code};
  box_->Post(std::move(r));
  return s;
}

}  // namespace tensorcal::daemon
