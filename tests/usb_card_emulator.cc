// A USB2852-class card emulated at the usbdevfs level (umockdev ioctl emulation).
#include "tests/usb_card_emulator.h"

#include <linux/ioctl.h>
#include <linux/usbdevice_fs.h>
#include <umockdev.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace tensorcal::testing {

namespace protocol = drivers::adc::protocol;

namespace {

constexpr const char* kSysPath = "/sys/devices/pci0000:00/usb1/1-1";
constexpr const char* kDevNode = "/dev/bus/usb/001/002";

usbdevfs_urb* Urb(UMockdevIoctlData* d) {
  return reinterpret_cast<usbdevfs_urb*>(d->data);
}

std::string Hex(const std::vector<uint8_t>& v) {
  std::string s;
  char b[4];
  for (uint8_t x : v) {
    std::snprintf(b, sizeof b, "%02x", x);
    s += b;
  }
  return s;
}

}  // namespace

bool UsbCardEmulator::InMockEnvironment() {
  // umockdev_in_mock_environment() answers false in 0.17 even when the preload
  // library is in the process; look for the library itself.
  std::FILE* maps = std::fopen("/proc/self/maps", "r");
  if (!maps) return false;
  char line[512];
  bool found = false;
  while (!found && std::fgets(line, sizeof line, maps)) {
    found = std::strstr(line, "libumockdev-preload") != nullptr;
  }
  std::fclose(maps);
  return found;
}

UsbCardEmulator::UsbCardEmulator(Options o) : o_(std::move(o)) {
  testbed_ = umockdev_testbed_new();
  handler_ = umockdev_ioctl_base_new();
  g_signal_connect_after(handler_, "handle-ioctl", G_CALLBACK(&UsbCardEmulator::OnIoctl),
                         this);
  AddDevice();
}

UsbCardEmulator::~UsbCardEmulator() {
  {
    std::lock_guard<std::mutex> l(mu_);
    for (UMockdevIoctlData* d : done_) umockdev_ioctl_data_unref(d);
    for (UMockdevIoctlData* d : waiting_) umockdev_ioctl_data_unref(d);
    done_.clear();
    waiting_.clear();
  }
  g_clear_object(&handler_);
  g_clear_object(&testbed_);
}

void UsbCardEmulator::AddDevice() {
  umockdev_testbed_attach_ioctl(testbed_, kDevNode, handler_, nullptr);
  // Device: USB 2.0, vendor class, VID:PID, strings 1-3; one configuration with
  // interface 0 and bulk IN endpoint 0x86 (512-byte packets).
  std::vector<uint8_t> d = {0x12,
                            0x01,
                            0x00,
                            0x02,
                            0xff,
                            0x00,
                            0x00,
                            0x40,
                            static_cast<uint8_t>(o_.vid & 0xff),
                            static_cast<uint8_t>(o_.vid >> 8),
                            static_cast<uint8_t>(o_.pid & 0xff),
                            static_cast<uint8_t>(o_.pid >> 8),
                            0x00,
                            0x01,
                            0x01,
                            0x02,
                            0x03,
                            0x01,
                            0x09,
                            0x02,
                            0x19,
                            0x00,
                            0x01,
                            0x01,
                            0x00,
                            0x80,
                            0x32,
                            0x09,
                            0x04,
                            0x00,
                            0x00,
                            0x01,
                            0xff,
                            0x00,
                            0x00,
                            0x00,
                            0x07,
                            0x05,
                            0x86,
                            0x02,
                            0x00,
                            0x02,
                            0x00};
  const std::string dev =
      std::string("P: ") + (kSysPath + 4) +
      "\nN: bus/usb/001/002\nE: SUBSYSTEM=usb\nE: DEVTYPE=usb_device\n"
      "E: DRIVER=usb\nE: BUSNUM=001\nE: DEVNUM=002\nE: DEVNAME=" +
      kDevNode +
      "\nA: busnum=1\\n\nA: devnum=2\\n\nA: speed=480\\n\n"
      "A: bConfigurationValue=1\\n\nH: descriptors=" +
      Hex(d) + "\n";
  umockdev_testbed_add_from_string(testbed_, dev.c_str(), nullptr);
}

void UsbCardEmulator::SetTransferLengths(std::vector<size_t> lengths) {
  std::lock_guard<std::mutex> l(mu_);
  lengths_ = std::move(lengths);
  next_length_ = 0;
}

void UsbCardEmulator::SetFrameLimit(uint64_t frames) {
  std::lock_guard<std::mutex> l(mu_);
  limit_ = frames;
  Pump();
}

void UsbCardEmulator::InjectOverrun(uint64_t at_frame, uint64_t lost) {
  std::lock_guard<std::mutex> l(mu_);
  overrun_ = {at_frame, lost};
}

void UsbCardEmulator::FailNextBulk(int status) {
  std::lock_guard<std::mutex> l(mu_);
  fail_next_ = status;
}

void UsbCardEmulator::Unplug() {
  std::lock_guard<std::mutex> l(mu_);
  unplugged_ = true;
  running_ = false;
  for (UMockdevIoctlData* d : waiting_) {
    Urb(d)->status = -ENODEV;
    Urb(d)->actual_length = 0;
    done_.push_back(d);
  }
  waiting_.clear();
  umockdev_testbed_uevent(testbed_, kSysPath, "remove");
  umockdev_testbed_remove_device(testbed_, kSysPath);
}

void UsbCardEmulator::Replug() {
  {
    std::lock_guard<std::mutex> l(mu_);
    unplugged_ = false;
    config_.reset();
    running_ = false;
    byte_in_frame_ = 0;  // a freshly powered card starts on a frame boundary
  }
  umockdev_testbed_detach_ioctl(testbed_, kDevNode, nullptr);
  AddDevice();
  umockdev_testbed_uevent(testbed_, kSysPath, "add");
}

std::optional<protocol::Configure> UsbCardEmulator::config() {
  std::lock_guard<std::mutex> l(mu_);
  return config_;
}
bool UsbCardEmulator::running() {
  std::lock_guard<std::mutex> l(mu_);
  return running_;
}
uint64_t UsbCardEmulator::frames_streamed() {
  std::lock_guard<std::mutex> l(mu_);
  return streamed_;
}
int UsbCardEmulator::status_reads() {
  std::lock_guard<std::mutex> l(mu_);
  return status_reads_;
}

int UsbCardEmulator::OnIoctl(UMockdevIoctlBase*, UMockdevIoctlClient* client,
                             void* self) {
  return static_cast<UsbCardEmulator*>(self)->Handle(client) ? TRUE : FALSE;
}

bool UsbCardEmulator::Fill(UMockdevIoctlData* d) {
  usbdevfs_urb* u = Urb(d);
  if (!running_ || overrun_flag_ || !config_ || streamed_ >= limit_) return false;
  const int first = config_->first_channel, channels = config_->last_channel - first + 1;
  const size_t frame_bytes = 2 * static_cast<size_t>(channels);
  size_t want = static_cast<size_t>(u->buffer_length);
  if (!lengths_.empty()) {
    const size_t l = lengths_[next_length_++ % lengths_.size()];
    if (l > 0) want = std::min(want, l);
  }
  auto* out = static_cast<uint8_t*>(u->buffer);  // the client's buffer: same process
  size_t n = 0;
  while (n < want && streamed_ < limit_) {
    if (byte_in_frame_ == 0 && overrun_ && card_frame_ == overrun_->first) {
      card_frame_ += overrun_->second;  // the FIFO overflowed: whole frames are lost
      overrun_.reset();
      overrun_flag_ = true;
      break;  // and the stream holds until STATUS is read
    }
    const size_t c = byte_in_frame_ / 2;
    const uint16_t code = Code(card_frame_, first + static_cast<int>(c));
    out[n++] = (byte_in_frame_ % 2 == 0) ? static_cast<uint8_t>(code & 0xff)
                                         : static_cast<uint8_t>(code >> 8);
    if (++byte_in_frame_ == frame_bytes) {
      byte_in_frame_ = 0;
      ++card_frame_;
      ++streamed_;
    }
  }
  if (n == 0) return false;
  u->actual_length = static_cast<int>(n);
  u->status = 0;
  return true;
}

void UsbCardEmulator::Pump() {
  while (!waiting_.empty() && Fill(waiting_.front())) {
    done_.push_back(waiting_.front());
    waiting_.pop_front();
  }
}

bool UsbCardEmulator::Handle(UMockdevIoctlClient* client) {
  const unsigned long request = umockdev_ioctl_client_get_request(client);
  UMockdevIoctlData* arg = umockdev_ioctl_client_get_arg(client);
  std::lock_guard<std::mutex> l(mu_);
  switch (request) {
    case USBDEVFS_GET_CAPABILITIES: {
      UMockdevIoctlData* d =
          umockdev_ioctl_data_resolve(arg, 0, sizeof(guint32), nullptr);
      *reinterpret_cast<guint32*>(d->data) =
          USBDEVFS_CAP_BULK_CONTINUATION | USBDEVFS_CAP_NO_PACKET_SIZE_LIM |
          USBDEVFS_CAP_REAP_AFTER_DISCONNECT | USBDEVFS_CAP_ZERO_PACKET;
      umockdev_ioctl_data_unref(d);
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    }
    case USBDEVFS_CLAIMINTERFACE:
    case USBDEVFS_RELEASEINTERFACE:
    case USBDEVFS_CLEAR_HALT:
    case USBDEVFS_RESET:
    case USBDEVFS_RESETEP:
      umockdev_ioctl_client_complete(client, unplugged_ ? -1 : 0,
                                     unplugged_ ? ENODEV : 0);
      return true;
    case USBDEVFS_SUBMITURB: {
      if (unplugged_) {
        umockdev_ioctl_client_complete(client, -1, ENODEV);
        return true;
      }
      UMockdevIoctlData* d =
          umockdev_ioctl_data_resolve(arg, 0, sizeof(usbdevfs_urb), nullptr);
      usbdevfs_urb* u = Urb(d);
      if (u->type == USBDEVFS_URB_TYPE_CONTROL) {
        auto* b = static_cast<uint8_t*>(u->buffer);
        const uint8_t type = b[0], req = b[1];
        const uint16_t value = static_cast<uint16_t>(b[2] | (b[3] << 8));
        const uint16_t length = static_cast<uint16_t>(b[6] | (b[7] << 8));
        int actual = 0, status = 0;
        if (type == protocol::kVendorOut && req == protocol::kConfigure) {
          auto c = protocol::DecodeConfigure(std::span<const uint8_t>(b + 8, length));
          if (c) {
            config_ = *c;
            actual = length;
          } else {
            status = -EPIPE;  // a real card STALLs a bad request
          }
        } else if (type == protocol::kVendorOut && req == protocol::kStart) {
          if (config_) {
            if (byte_in_frame_ != 0) {  // START begins on a frame boundary
              byte_in_frame_ = 0;
              ++card_frame_;
            }
            running_ = true;
            Pump();
          } else {
            status = -EPIPE;
          }
        } else if (type == protocol::kVendorOut && req == protocol::kStop) {
          running_ = false;
        } else if (type == protocol::kVendorIn && req == protocol::kStatus &&
                   length >= 4) {
          ++status_reads_;
          const auto s = protocol::EncodeStatus({running_, overrun_flag_, 0});
          std::memcpy(b + 8, s.data(), 4);
          actual = 4;
          if (overrun_flag_) {
            // Reading STATUS acknowledges the overrun; the card replies, then
            // resumes the stream.
            overrun_flag_ = false;
            u->actual_length = actual;
            u->status = 0;
            done_.push_back(d);
            Pump();
            umockdev_ioctl_client_complete(client, 0, 0);
            return true;
          }
        } else if (type == 0x80 && req == 6 &&
                   (value >> 8) == 3) {  // GET_DESCRIPTOR string
          std::vector<uint8_t> s;
          if ((value & 0xff) == 0) {
            s = {4, 3, 0x09, 0x04};
          } else {
            const std::string text =
                (value & 0xff) == 3 ? o_.serial : "tensorcal emulated card";
            s = {static_cast<uint8_t>(2 + 2 * text.size()), 3};
            for (char ch : text) {
              s.push_back(static_cast<uint8_t>(ch));
              s.push_back(0);
            }
          }
          actual = std::min<int>(length, static_cast<int>(s.size()));
          std::memcpy(b + 8, s.data(), actual);
        } else {
          status = -EPIPE;
        }
        u->actual_length = actual;
        u->status = status;
        done_.push_back(d);
      } else if (u->type == USBDEVFS_URB_TYPE_BULK && u->endpoint == protocol::kBulkIn) {
        if (fail_next_ != 0 && running_) {
          u->status = fail_next_;
          u->actual_length = 0;
          fail_next_ = 0;
          done_.push_back(d);
        } else if (waiting_.empty() && Fill(d)) {
          done_.push_back(d);
        } else {
          waiting_.push_back(d);
        }
      } else {
        umockdev_ioctl_data_unref(d);
        umockdev_ioctl_client_complete(client, -1, EINVAL);
        return true;
      }
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    }
    case USBDEVFS_REAPURB:
    case USBDEVFS_REAPURBNDELAY: {
      if (done_.empty()) {
        umockdev_ioctl_client_complete(client, -1, unplugged_ ? ENODEV : EAGAIN);
        return true;
      }
      UMockdevIoctlData* d = done_.front();
      done_.pop_front();
      UMockdevIoctlData* ptr =
          umockdev_ioctl_data_resolve(arg, 0, sizeof(void*), nullptr);
      umockdev_ioctl_data_set_ptr(ptr, 0, d);
      umockdev_ioctl_data_unref(ptr);
      umockdev_ioctl_data_unref(d);
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    }
    case USBDEVFS_DISCARDURB: {
      const gulong addr = reinterpret_cast<gulong>(*reinterpret_cast<void**>(arg->data));
      for (auto it = waiting_.begin(); it != waiting_.end(); ++it) {
        if ((*it)->client_addr == addr) {
          Urb(*it)->status = -ENOENT;
          Urb(*it)->actual_length = 0;
          done_.push_back(*it);
          waiting_.erase(it);
          umockdev_ioctl_client_complete(client, 0, 0);
          return true;
        }
      }
      umockdev_ioctl_client_complete(client, -1, EINVAL);
      return true;
    }
    default:
      return false;
  }
}

}  // namespace tensorcal::testing
