// A magnetometer with a Modbus interface for tests: a real libmodbus server on
// loopback, as an instrument would be (tmi_test, parts_test).
#pragma once

#include <modbus/modbus.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cstdint>
#include <cstring>
#include <mutex>
#include <thread>

namespace tensorcal::testing {

// A magnetometer that speaks Modbus TCP: a libmodbus server with the field in
// input registers 10-11 and a quality in 12.
class ModbusMagnetometer {
 public:
  ModbusMagnetometer() {
    ctx_ = modbus_new_tcp("127.0.0.1", 0);
    map_ = modbus_mapping_new(0, 0, 0, 20);
    listen_ = modbus_tcp_listen(ctx_, 1);
    sockaddr_in a{};
    socklen_t len = sizeof a;
    getsockname(listen_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this] {
      int s = modbus_tcp_accept(ctx_, &listen_);
      if (s < 0) return;
      uint8_t q[MODBUS_TCP_MAX_ADU_LENGTH];
      while (!stop_) {
        const int rc = modbus_receive(ctx_, q);
        if (rc > 0) {
          std::lock_guard<std::mutex> l(mu_);
          modbus_reply(ctx_, q, rc, map_);
        } else if (rc == -1) {
          break;
        }
      }
    });
  }
  ~ModbusMagnetometer() {
    stop_ = true;
    shutdown(listen_, SHUT_RDWR);
    modbus_close(ctx_);
    thread_.join();
    close(listen_);
    modbus_mapping_free(map_);
    modbus_free(ctx_);
  }
  void SetFloat(float v, uint16_t quality) {
    uint32_t u;
    std::memcpy(&u, &v, 4);
    Set(u, quality);
  }
  void Set(uint32_t u, uint16_t quality) {
    std::lock_guard<std::mutex> l(mu_);
    map_->tab_input_registers[10] = static_cast<uint16_t>(u >> 16);
    map_->tab_input_registers[11] = static_cast<uint16_t>(u & 0xffff);
    map_->tab_input_registers[12] = quality;
  }
  int port() const { return port_; }

 private:
  modbus_t* ctx_;
  modbus_mapping_t* map_;
  int listen_ = -1, port_ = 0;
  std::mutex mu_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace tensorcal::testing
