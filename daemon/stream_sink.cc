// StreamSink: the TCP stream as an output.
#include "daemon/stream_sink.h"

namespace tensorcal::daemon {

// STATUS lines are left out: a stream client asks for its own, with its counters.
void StreamSink::Publish(std::span<const Line> lines) {
  texts_.clear();
  for (const Line& l : lines)
    if (l.cls != LineClass::kStatus) texts_.emplace_back(l.json);
  if (!texts_.empty()) server_->Publish(std::span<const std::string>(texts_));
}

}  // namespace tensorcal::daemon
