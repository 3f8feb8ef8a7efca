// `tensorcal console`: the operator's web page, a process of its own beside
// tensorcald so that no browser can slow acquisition. It takes ONE stream
// connection to a rig (--connect) or one MQTT subscription to every rig on a
// broker (--mqtt), keeps a RigView per rig, and serves one page, its live
// updates (Server-Sent Events) and its JSON to any number of browsers, all from
// one shared snapshot rebuilt at most twice a second (docs/console.md).
//
//   ConsoleOptions o;
//   o.connect = "127.0.0.1:4850";
//   std::string why;
//   if (!o.IsValid(&why)) return Error(why);
//   auto c = Console::Start(o);          // binds, connects, serves
//   if (!c) return Error(c.error());
//   (*c)->Wait();                        // until Stop() (a signal)
//
// Security: a listen address off loopback needs a token file; with one, every
// request carries the token in "Authorization: Bearer TOKEN" or the cookie the
// login form sets, or gets 401; a token in a URL is refused (401) even when it
// is right, since URLs end up in logs and browser histories.
#pragma once

#include <memory>
#include <string>

#include "common/result.h"
#include "console/rig_view.h"

namespace tensorcal::console {

struct ConsoleOptions {
  std::string listen = "127.0.0.1:8080";  // ADDRESS:PORT of the page; port 0: any free
  std::string connect{};                  // ADDRESS:PORT of one rig's stream, or
  std::string mqtt{};                // HOST:PORT, mqtt://HOST:PORT or mqtts://HOST:PORT
  std::string ca_file{};             // --mqtt over TLS: the broker's CA (PEM)
  std::string credentials_file{};    // --mqtt: user:password, mode 0600
  std::string token_file{};          // the console's access token (one line, mode 0600)
  std::string control_token_file{};  // the daemon's [stream] control_token_file: enables
                                     // "start the configured session now" (--connect)
  std::string disk{};                // a folder whose file system's use the board shows
                                     // when the rig's STATUS has no disk member
  std::string sessions_dir{};        // STATE_DIR/sessions: serves each session's report
  double status_every_s = 1;         // {"cmd":"status"} this often on the stream
  double snapshot_every_s = 0.5;     // the page's update period at most
  size_t max_event_clients = 48;     // live pages at once; more get 503
  RigViewOptions view{};
  bool IsValid(std::string* error) const;
};

// Whether an ADDRESS of ADDRESS:PORT is a loopback one (127.*, localhost, ::1).
bool IsLoopbackListen(const std::string& listen);

// Reads a token file: one line, at least 16 characters, not readable by group
// or others. The error names the file.
Result<std::string> ReadTokenFile(const std::string& path);

class Console {
 public:
  static Result<std::unique_ptr<Console>> Start(const ConsoleOptions& o);
  ~Console();
  int port() const;  // the page's port (the real one when listen's was 0)
  void Wait();       // until Stop()
  void Stop();       // from any thread (not a signal handler)
  struct Impl;

 private:
  explicit Console(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace tensorcal::console
