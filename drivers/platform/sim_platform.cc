// A simulated rotation platform: a real Modbus server.
#include "drivers/platform/sim_platform.h"

#include <arpa/inet.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "drivers/modbus_endpoint.h"

namespace tensorcal::drivers::platform {
namespace {

modbus_t* Ctx(void* p) { return static_cast<modbus_t*>(p); }
modbus_mapping_t* Map(void* p) { return static_cast<modbus_mapping_t*>(p); }

}  // namespace

bool SimPlatformOptions::IsValid(std::string* error) const {
  if (!IsModbusEndpoint(listen)) {
    *error = "listen must be tcp://HOST:PORT or rtu:/dev/ttyX";
    return false;
  }
  if (!(rate_deg_s > 0) || settle_s < 0) {
    *error = "rate_deg_s must be > 0 and settle_s ≥ 0";
    return false;
  }
  return map.IsValid(error);
}

Result<std::unique_ptr<SimPlatform>> SimPlatform::Create(const SimPlatformOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error("sim-platform: " + why);
  std::unique_ptr<SimPlatform> s(new SimPlatform(o));
  const RegisterMap& m = o.map;
  const int holding = std::max(m.target_base + 6, m.command_register + 1);
  const int input = m.InputFirst() + m.InputCount();
  s->mapping_ = modbus_mapping_new(0, 0, holding, input);
  Result<modbus_t*> made =
      NewModbusContext(o.listen, {o.baud, o.parity, o.data_bits, o.stop_bits});
  if (!made) return Error("sim-platform: " + made.error());
  s->ctx_ = *made;
  if (o.listen.rfind("tcp://", 0) == 0) {
    s->listen_fd_ = modbus_tcp_listen(Ctx(s->ctx_), 8);
    if (s->listen_fd_ < 0) {
      return Error("sim-platform: cannot listen on " + o.listen + ": " +
                   modbus_strerror(errno));
    }
    sockaddr_in a{};
    socklen_t len = sizeof a;
    getsockname(s->listen_fd_, reinterpret_cast<sockaddr*>(&a), &len);
    s->port_ = ntohs(a.sin_port);
  } else {
    if (modbus_connect(Ctx(s->ctx_)) != 0) {
      return Error("sim-platform: cannot open " + o.listen + ": " +
                   modbus_strerror(errno));
    }
    modbus_set_slave(Ctx(s->ctx_), m.unit_id);
    modbus_set_indication_timeout(Ctx(s->ctx_), 0, 20000);
  }
  s->state_.attitude_deg = s->target_ = o.start_deg;
  s->state_.in_position = true;
  s->state_.homed = false;
  s->last_ = s->arrived_ = std::chrono::steady_clock::now();
  return s;
}

SimPlatform::~SimPlatform() {
  Stop();
  for (int fd : clients_) close(fd);
  if (listen_fd_ >= 0) close(listen_fd_);
  if (ctx_) {
    modbus_close(Ctx(ctx_));
    modbus_free(Ctx(ctx_));
  }
  if (mapping_) modbus_mapping_free(Map(mapping_));
}

void SimPlatform::Start() {
  if (thread_.joinable()) return;
  stop_ = false;
  started_ = std::chrono::steady_clock::now();
  thread_ = std::thread([this] { Run(); });
}

void SimPlatform::Stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

void SimPlatform::SetFault(uint16_t code) {
  std::lock_guard<std::mutex> l(mu_);
  state_.fault = code != 0;
  state_.fault_code = code;
  if (code) {
    target_ = state_.attitude_deg;  // a faulted platform stops where it is
    state_.moving = false;
  }
}

Vec3 SimPlatform::attitude() const {
  std::lock_guard<std::mutex> l(mu_);
  return state_.attitude_deg;
}

void SimPlatform::Step(std::chrono::steady_clock::time_point now) {
  const double dt = std::chrono::duration<double>(now - last_).count();
  last_ = now;
  const Vec3 d = target_ - state_.attitude_deg;
  const double max_step = o_.rate_deg_s * dt;
  bool arrived = true;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) > max_step) {
      state_.attitude_deg[a] += std::copysign(max_step, d[a]);
      arrived = false;
    } else {
      state_.attitude_deg[a] = target_[a];
    }
  }
  if (!arrived) {
    state_.moving = true;
    state_.in_position = false;
    arrived_ = now;
  } else {
    state_.moving = false;
    state_.in_position =
        !state_.fault &&
        std::chrono::duration<double>(now - arrived_).count() >= o_.settle_s;
    if (homing_ && state_.in_position) {
      state_.homed = true;
      homing_ = false;
    }
  }
}

void SimPlatform::Handle(const uint8_t* query, int length) {
  ++requests_;
  const double up_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  if (o_.silent_after_s >= 0 && up_s > o_.silent_after_s) {
    silent_ = o_.silent_for_s < 0 || up_s < o_.silent_after_s + o_.silent_for_s;
  }
  if (silent_) return;
  modbus_t* ctx = Ctx(ctx_);
  modbus_mapping_t* m = Map(mapping_);
  if (const int e = exception_.load(); e != 0) {
    modbus_reply_exception(ctx, query, static_cast<unsigned>(e));
    return;
  }
  {
    std::lock_guard<std::mutex> l(mu_);
    Step(std::chrono::steady_clock::now());
    EncodeState(state_, o_.map,
                std::span<uint16_t>(m->tab_input_registers + o_.map.InputFirst(),
                                    static_cast<size_t>(o_.map.InputCount())));
  }
  modbus_reply(ctx, query, length, m);
  uint16_t& cmd = m->tab_registers[o_.map.command_register];
  if (cmd == 0) return;
  std::lock_guard<std::mutex> l(mu_);
  std::array<uint16_t, 6> t;
  std::copy_n(m->tab_registers + o_.map.target_base, 6, t.begin());
  switch (cmd) {
    case static_cast<uint16_t>(Command::kMove):
      if (!state_.fault) target_ = DecodeAttitude(t, o_.map);
      break;
    case static_cast<uint16_t>(Command::kStop):
      target_ = state_.attitude_deg;
      break;
    case static_cast<uint16_t>(Command::kHome):
      if (!state_.fault) {
        target_ = Vec3::Zero();
        homing_ = true;
      }
      break;
    default:
      break;
  }
  state_.in_position = false;
  arrived_ = std::chrono::steady_clock::now();
  cmd = 0;
}

void SimPlatform::Run() {
  uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
  modbus_t* ctx = Ctx(ctx_);
  while (!stop_) {
    {
      std::lock_guard<std::mutex> l(mu_);
      Step(std::chrono::steady_clock::now());
    }
    if (listen_fd_ < 0) {  // RTU: one line, one master
      const int rc = modbus_receive(ctx, query);
      if (rc > 0) Handle(query, rc);
      continue;
    }
    fd_set set;
    FD_ZERO(&set);
    FD_SET(listen_fd_, &set);
    int top = listen_fd_;
    for (int fd : clients_) {
      FD_SET(fd, &set);
      top = std::max(top, fd);
    }
    timeval tv{0, 20000};
    if (select(top + 1, &set, nullptr, nullptr, &tv) <= 0) continue;
    if (FD_ISSET(listen_fd_, &set)) {
      const int fd = accept(listen_fd_, nullptr, nullptr);
      if (fd >= 0) clients_.push_back(fd);
    }
    for (auto it = clients_.begin(); it != clients_.end();) {
      if (!FD_ISSET(*it, &set)) {
        ++it;
        continue;
      }
      modbus_set_socket(ctx, *it);
      const int rc = modbus_receive(ctx, query);
      if (rc > 0) {
        Handle(query, rc);
        ++it;
      } else if (rc == -1) {
        close(*it);
        it = clients_.erase(it);
      } else {
        ++it;
      }
    }
  }
}

}  // namespace tensorcal::drivers::platform
