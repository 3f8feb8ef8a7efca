// StreamSink: the TCP stream as an output.
#include "daemon/stream_sink.h"

namespace tensorcal::daemon {

void StreamSink::Publish(std::span<const Line> lines) {
  texts_.resize(lines.size());
  for (size_t k = 0; k < lines.size(); ++k) texts_[k].assign(lines[k].json);
  server_->Publish(std::span<const std::string>(texts_));
}

}  // namespace tensorcal::daemon
