// The magnetometer over a serial port (termios).
#include <fcntl.h>
#include <poll.h>
#include <sys/file.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "drivers/tmi/tmi.h"

namespace tensorcal::drivers::tmi {
namespace {

speed_t Speed(int baud) {
  switch (baud) {
    case 1200:
      return B1200;
    case 2400:
      return B2400;
    case 4800:
      return B4800;
    case 9600:
      return B9600;
    case 19200:
      return B19200;
    case 38400:
      return B38400;
    case 57600:
      return B57600;
    case 115200:
      return B115200;
    case 230400:
      return B230400;
    case 460800:
      return B460800;
    default:
      return 0;
  }
}

class SerialTmi final : public TmiSource {
 public:
  SerialTmi(int fd, SerialOptions o, std::unique_ptr<LineParser> p)
      : fd_(fd), options_(std::move(o)), parser_(std::move(p)) {
    framer_.Reset();  // whatever sat in the buffer may be half a line
  }
  ~SerialTmi() override { close(fd_); }

  Status Poll(int timeout_ms, std::vector<TmiReading>* out) override {
    pollfd p{fd_, POLLIN, 0};
    const int n = poll(&p, 1, timeout_ms);
    if (n < 0 && errno != EINTR) return Fail("poll");
    if (n <= 0) return Status::Ok();
    if (p.revents & (POLLERR | POLLNVAL))
      return Error(name() + ": the device reported an error");
    char buf[4096];
    for (;;) {
      const ssize_t got = read(fd_, buf, sizeof buf);
      if (got < 0 && (errno == EAGAIN || errno == EINTR)) break;
      if (got < 0) return Fail("read");
      if (got == 0) {
        if (p.revents & POLLHUP) return Error(name() + ": the device hung up");
        break;
      }
      const Timestamp at = Timestamp::Now();
      for (const std::string& line : framer_.Feed({buf, static_cast<size_t>(got)})) {
        ++counters_.lines;
        const TmiParse r = parser_->Parse(line);
        switch (r.outcome) {
          case ParseOutcome::kReading:
            ++counters_.readings;
            out->push_back(
                {r.line.field_nT, r.line.quality, r.line.device_time, at, line});
            break;
          case ParseOutcome::kLowQuality:
            ++counters_.low_quality;
            Reject(at, line, r.why);
            break;
          case ParseOutcome::kGarbage:
            ++counters_.garbage;
            Reject(at, line, r.why);
            break;
        }
      }
      counters_.overlong = framer_.overlong();
      if (static_cast<size_t>(got) < sizeof buf) break;
    }
    return Status::Ok();
  }
  const TmiCounters& counters() const override { return counters_; }
  std::string name() const override { return "serial:" + options_.device; }
  void TakeRejected(std::vector<TmiRejected>* out) override { rejected_.MoveTo(out); }

 private:
  void Reject(const Timestamp& at, const std::string& line, const std::string& why) {
    rejected_.Add({at, line, why});
  }
  RejectedHold rejected_;
  Status Fail(const char* what) const {
    return Error(name() + ": " + what + " failed: " + std::strerror(errno));
  }
  int fd_;
  SerialOptions options_;
  std::unique_ptr<LineParser> parser_;
  LineFramer framer_;
  TmiCounters counters_;
};

}  // namespace

bool SerialOptions::IsValid(std::string* error) const {
  if (device.empty()) {
    *error = "device is empty";
    return false;
  }
  if (Speed(baud) == 0) {
    *error = "baud " + std::to_string(baud) + " is not a standard rate";
    return false;
  }
  if (parity != 'N' && parity != 'E' && parity != 'O') {
    *error = "parity must be N, E or O";
    return false;
  }
  if (data_bits != 7 && data_bits != 8) {
    *error = "data_bits must be 7 or 8";
    return false;
  }
  if (stop_bits != 1 && stop_bits != 2) {
    *error = "stop_bits must be 1 or 2";
    return false;
  }
  return parser.IsValid(error);
}

Result<std::unique_ptr<TmiSource>> OpenSerialTmi(const SerialOptions& o) {
  const std::string who = "serial:" + o.device;
  std::string why;
  if (!o.IsValid(&why)) return Error(who + ": " + why);
  Result<std::unique_ptr<LineParser>> parser = LineParser::Create(o.parser);
  if (!parser) return Error(who + ": " + parser.error());
  const int fd = open(o.device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return Error(who + ": cannot open: " + std::strerror(errno));
  auto fail = [fd, &who](const std::string& m) {
    close(fd);
    return Error(who + ": " + m);
  };
  termios t{};
  if (tcgetattr(fd, &t) != 0)
    return fail("not a serial port (" + std::string(std::strerror(errno)) + ")");
  if (flock(fd, LOCK_EX | LOCK_NB) != 0)
    return fail("busy: another program holds the port");
  cfmakeraw(&t);
  cfsetispeed(&t, Speed(o.baud));
  cfsetospeed(&t, Speed(o.baud));
  t.c_cflag &= ~static_cast<tcflag_t>(CSIZE | PARENB | PARODD | CSTOPB | CRTSCTS);
  t.c_cflag |= (o.data_bits == 7 ? CS7 : CS8) | CLOCAL | CREAD;
  if (o.parity != 'N') t.c_cflag |= PARENB;
  if (o.parity == 'O') t.c_cflag |= PARODD;
  if (o.stop_bits == 2) t.c_cflag |= CSTOPB;
  t.c_cc[VMIN] = 0;
  t.c_cc[VTIME] = 0;
  if (tcsetattr(fd, TCSANOW, &t) != 0) {
    return fail(std::string("cannot configure the port: ") + std::strerror(errno));
  }
  return std::unique_ptr<TmiSource>(new SerialTmi(fd, o, std::move(*parser)));
}

}  // namespace tensorcal::drivers::tmi
