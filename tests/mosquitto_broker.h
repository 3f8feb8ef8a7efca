// A real mosquitto broker for the MQTT tests and benches: started on a free
// loopback port with its own config file in a given folder, stopped and started
// again on the same port (an outage), and a subscriber that records what arrives.
#pragma once

#include <mosquitto.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "tests/loopback_port.h"

namespace tensorcal::testing {

inline constexpr const char* kMosquitto = "/usr/sbin/mosquitto";

struct BrokerOptions {
  std::string cafile, certfile, keyfile;  // all three: a TLS listener
  std::string password_file;              // "" : anonymous clients allowed
};

class Broker {
 public:
  Broker(std::filesystem::path dir, BrokerOptions o = {})
      : dir_(std::move(dir)), o_(std::move(o)), port_(FreeLoopbackPort()) {}
  ~Broker() { Stop(); }
  int port() const { return port_; }

  // Starts it (again, on the same port and with the same persistence) and waits
  // until it accepts connections.
  bool Start() {
    const std::filesystem::path conf = dir_ / "mosquitto.conf";
    std::ofstream c(conf);
    c << "listener " << port_ << " 127.0.0.1\n"
      << "user root\npersistence true\npersistence_location " << dir_.string() << "/\n"
      << "max_queued_messages 0\nlog_dest file " << (dir_ / "mosquitto.log").string()
      << "\n";
    if (!o_.cafile.empty()) {
      c << "cafile " << o_.cafile << "\ncertfile " << o_.certfile << "\nkeyfile "
        << o_.keyfile << "\n";
    }
    if (o_.password_file.empty()) {
      c << "allow_anonymous true\n";
    } else {
      c << "allow_anonymous false\npassword_file " << o_.password_file << "\n";
    }
    c.close();
    pid_ = fork();
    if (pid_ == 0) {
      execl(kMosquitto, kMosquitto, "-c", conf.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    return WaitFor([&] { return AcceptsOnLoopback(port_); }, 10);
  }
  void Stop() {
    if (pid_ <= 0) return;
    kill(pid_, SIGTERM);
    waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }

 private:
  std::filesystem::path dir_;
  BrokerOptions o_;
  int port_;
  pid_t pid_ = -1;
};

// A subscriber with a persistent session (it gets what was published while it
// or the broker was down), on its own libmosquitto thread.
class Subscriber {
 public:
  struct Message {
    std::string topic, payload;
    bool retained;
  };
  // on_message: called on the library's thread before the message is recorded
  // (a slow subscriber sleeps there).
  Subscriber(int port, std::string topic, std::string id = "test-subscriber",
             std::function<void()> on_message = {})
      : topic_(std::move(topic)), on_message_(std::move(on_message)) {
    mosquitto_lib_init();
    m_ = mosquitto_new(id.c_str(), false, this);
    mosquitto_connect_callback_set(m_, [](mosquitto* m, void* p, int rc) {
      auto* s = static_cast<Subscriber*>(p);
      if (rc == 0) mosquitto_subscribe(m, nullptr, s->topic_.c_str(), 1);
    });
    mosquitto_subscribe_callback_set(m_, [](mosquitto*, void* p, int, int, const int*) {
      static_cast<Subscriber*>(p)->subscribed_ = true;
    });
    mosquitto_message_callback_set(
        m_, [](mosquitto*, void* p, const mosquitto_message* msg) {
          auto* s = static_cast<Subscriber*>(p);
          if (s->on_message_) s->on_message_();
          std::lock_guard<std::mutex> l(s->mu_);
          s->got_.push_back({msg->topic,
                             std::string(static_cast<const char*>(msg->payload),
                                         static_cast<size_t>(msg->payloadlen)),
                             msg->retain});
        });
    mosquitto_reconnect_delay_set(m_, 1, 1, false);
    mosquitto_connect_async(m_, "127.0.0.1", port, 30);
    mosquitto_loop_start(m_);
  }
  // The loop thread ends by itself once disconnect is set. It is not cancelled
  // (loop_stop(…, true)): a cancel inside a slow on_message callback leaves the
  // message libmosquitto allocated for it unfreed, which LeakSanitizer reports.
  ~Subscriber() {
    mosquitto_disconnect(m_);
    mosquitto_loop_stop(m_, false);
    mosquitto_destroy(m_);
  }
  bool WaitSubscribed(double seconds = 10) {
    return WaitFor([&] { return subscribed_.load(); }, seconds);
  }
  std::vector<Message> messages() const {
    std::lock_guard<std::mutex> l(mu_);
    return got_;
  }
  size_t count(const std::string& topic_suffix) const {
    std::lock_guard<std::mutex> l(mu_);
    size_t n = 0;
    for (const Message& m : got_) n += m.topic.ends_with(topic_suffix);
    return n;
  }

 private:
  std::string topic_;
  std::function<void()> on_message_;
  mosquitto* m_ = nullptr;
  std::atomic<bool> subscribed_{false};
  mutable std::mutex mu_;
  std::vector<Message> got_;
};

}  // namespace tensorcal::testing
