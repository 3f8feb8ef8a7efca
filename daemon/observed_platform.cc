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

// Every command goes into the capture with its outcome, accepted or not.
Status ObservedPlatform::Command(capture::PlatformCommand::Kind kind,
                                 const platform::Vec3& a, const Status& s) {
  if (!s) {
    board_->Add(Counter::kDeviceErrors);
    board_->DeviceError("platform", s.error());
  }
  box_->Post(capture::PlatformCommandRecord(
      drivers::Timestamp::Now(),
      {kind, a.x(), a.y(), a.z(), s ? std::string() : s.error()}));
  return s;
}

Status ObservedPlatform::MoveTo(const platform::Vec3& a) {
  return Command(capture::PlatformCommand::Kind::kMove, a, real_->MoveTo(a));
}

Status ObservedPlatform::Stop() {
  return Command(capture::PlatformCommand::Kind::kStop, {0, 0, 0}, real_->Stop());
}

Status ObservedPlatform::Home() {
  return Command(capture::PlatformCommand::Kind::kHome, {0, 0, 0}, real_->Home());
}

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
  box_->Post(capture::PlatformRecord(
      drivers::Timestamp::Now(),
      {s->attitude_deg.x(), s->attitude_deg.y(), s->attitude_deg.z(),
       static_cast<uint16_t>(s->moving | s->in_position << 1 | s->fault << 2 |
                             s->homed << 3),
       s->fault_code}));
  return s;
}

}  // namespace tensorcal::daemon
