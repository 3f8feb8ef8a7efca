// StreamSink: the TCP stream (daemon/stream_server.h) as an output of the
// fan-out: every line to every client, each client with its own bounded queue.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "daemon/sink.h"
#include "daemon/stream_server.h"

namespace tensorcal::daemon {

class StreamSink final : public Sink {
 public:
  explicit StreamSink(std::unique_ptr<StreamServer> server)
      : server_(std::move(server)) {}
  std::string_view name() const override { return "stream"; }
  // One lock and one wake-up of the server per call (a block's frames).
  void Publish(std::span<const Line> lines) override;
  SinkHealth Health() const override {
    SinkHealth h;
    h.dropped = server_->dropped();
    return h;
  }
  const StreamServer& server() const { return *server_; }

 private:
  std::unique_ptr<StreamServer> server_;
  std::vector<std::string> texts_;  // reused: the server takes strings
};

}  // namespace tensorcal::daemon
