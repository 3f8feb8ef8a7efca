// The USB ADC card over libusb: asynchronous bulk transfers, unplug and replug.
#include <libusb.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <thread>

#include "drivers/adc/adc.h"
#include "drivers/adc/decoder.h"
#include "drivers/adc/protocol.h"

namespace tensorcal::drivers::adc {
namespace {

std::string Hex4(uint16_t v) {
  char b[8];
  std::snprintf(b, sizeof b, "%04x", v);
  return b;
}

class UsbAdc final : public AdcDevice {
 public:
  UsbAdc(libusb_context* ctx, AdcOptions o)
      : ctx_(ctx), o_(std::move(o)), decoder_(o_.channels()) {
    const size_t frame = 2 * static_cast<size_t>(o_.channels());
    const size_t frames =
        std::max<size_t>(1, static_cast<size_t>(o_.rate_hz * o_.transfer_ms / 1000));
    transfer_bytes_ = (frames * frame + 511) / 512 * 512;
    pending_.channels = o_.channels();
  }
  ~UsbAdc() override {
    // The card may already be gone (its unplug was reported then); a STOP that
    // fails on a card still there is the one thing worth saying.
    if (Status s = Stop(); !s && !unplugged_)
      std::fprintf(stderr, "%s\n", s.error().c_str());
    Close();
    libusb_exit(ctx_);
  }

  Status OpenDevice() {
    libusb_device** list = nullptr;
    const ssize_t n = libusb_get_device_list(ctx_, &list);
    if (n < 0)
      return Error(name() +
                   ": cannot list USB devices: " + libusb_strerror(static_cast<int>(n)));
    std::string why = "not found";
    for (ssize_t k = 0; k < n && !handle_; ++k) {
      libusb_device_descriptor d{};
      if (libusb_get_device_descriptor(list[k], &d) != 0) continue;
      if (d.idVendor != o_.vid || d.idProduct != o_.pid) continue;
      libusb_device_handle* h = nullptr;
      const int rc = libusb_open(list[k], &h);
      if (rc != 0) {
        why = std::string("cannot open: ") + libusb_strerror(rc) +
              (rc == LIBUSB_ERROR_ACCESS
                   ? " (install the udev rule, or run as the tensorcal user)"
                   : "");
        continue;
      }
      if (!o_.serial.empty()) {
        unsigned char s[128] = {};
        const int len = d.iSerialNumber ? libusb_get_string_descriptor_ascii(
                                              h, d.iSerialNumber, s, sizeof s)
                                        : -1;
        if (len < 0 || o_.serial != reinterpret_cast<char*>(s)) {
          libusb_close(h);
          why = "no card with serial " + o_.serial;
          continue;
        }
      }
      handle_ = h;
    }
    libusb_free_device_list(list, 1);
    if (!handle_) return Error(name() + ": " + why);
    const int rc = libusb_claim_interface(handle_, protocol::kInterface);
    if (rc != 0) {
      Close();
      return Error(
          name() + ": cannot claim interface 0: " + libusb_strerror(rc) +
          (rc == LIBUSB_ERROR_BUSY ? " (busy: another program has the card)" : ""));
    }
    return Status::Ok();
  }

  Status Start() override {
    if (!handle_) return Error(name() + ": not open");
    protocol::Configure c;
    c.first_channel = static_cast<uint8_t>(o_.first_channel);
    c.last_channel = static_cast<uint8_t>(o_.last_channel);
    c.range = *protocol::RangeFromVolts(o_.range_v);
    c.rate = o_.rate_hz;
    auto payload = protocol::EncodeConfigure(c);
    if (Status s =
            Control(protocol::kConfigure, payload.data(), payload.size(), "CONFIGURE");
        !s)
      return s;
    decoder_.Reset();
    if (Status s = Control(protocol::kStart, nullptr, 0, "START"); !s) return s;
    running_ = true;
    for (int k = 0; k < o_.transfers; ++k) {
      libusb_transfer* t = libusb_alloc_transfer(0);
      buffers_.emplace_back(transfer_bytes_);
      libusb_fill_bulk_transfer(t, handle_, protocol::kBulkIn, buffers_.back().data(),
                                static_cast<int>(transfer_bytes_), &UsbAdc::Callback,
                                this, 0);
      const int rc = libusb_submit_transfer(t);
      if (rc != 0) {
        libusb_free_transfer(t);
        buffers_.pop_back();
        return Error(name() + ": cannot submit a bulk transfer on endpoint 0x86: " +
                     libusb_strerror(rc));
      }
      transfers_.push_back(t);
      ++in_flight_;
    }
    return Status::Ok();
  }

  Status Stop() override {
    if (!running_) return Status::Ok();
    running_ = false;
    for (libusb_transfer* t : transfers_) libusb_cancel_transfer(t);
    if (status_in_flight_) libusb_cancel_transfer(status_);
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    while (in_flight_ > 0 && std::chrono::steady_clock::now() < end) {
      timeval tv{0, 10000};
      libusb_handle_events_timeout_completed(ctx_, &tv, nullptr);
    }
    FreeTransfers();
    if (handle_ && !unplugged_) return Control(protocol::kStop, nullptr, 0, "STOP");
    return Status::Ok();
  }

  Status Poll(int timeout_ms, std::vector<AdcBlock>* blocks,
              std::vector<AdcEvent>* events) override {
    events_ = events;
    if (unplugged_) {
      TryReconnect(timeout_ms);
    } else if (running_) {
      timeval tv{timeout_ms / 1000, (timeout_ms % 1000) * 1000};
      const uint64_t before = counters_.frames;
      libusb_handle_events_timeout_completed(ctx_, &tv, nullptr);
      // Ask for STATUS whenever the stream stalls (a held stream means an
      // overrun), and every few polls while it flows.
      if (!unplugged_ && (counters_.frames == before || ++polls_ % 8 == 0))
        RequestStatus();
      if (restart_ && !unplugged_) Restart();
    }
    events_ = nullptr;
    for (AdcBlock& b : finished_) blocks->push_back(std::move(b));
    finished_.clear();
    if (!pending_.codes.empty()) {
      blocks->push_back(std::move(pending_));
      pending_ = AdcBlock();
      pending_.channels = o_.channels();
      pending_.first_frame = counters_.frames;
    }
    return Status::Ok();
  }

  const AdcCounters& counters() const override { return counters_; }
  std::string name() const override {
    return "adc " + Hex4(o_.vid) + ":" + Hex4(o_.pid) +
           (o_.serial.empty() ? "" : " serial " + o_.serial);
  }

 private:
  Status Control(uint8_t request, uint8_t* data, size_t len, const char* what) {
    const int rc = libusb_control_transfer(handle_, protocol::kVendorOut, request, 0, 0,
                                           data, static_cast<uint16_t>(len),
                                           static_cast<unsigned>(o_.control_timeout_ms));
    if (rc < 0)
      return Error(name() + ": " + what + " (vendor request 0x0" +
                   std::to_string(request) + ") failed: " + libusb_strerror(rc));
    return Status::Ok();
  }

  // STATUS goes out as an asynchronous transfer so that its reply is handled in
  // completion order with the bulk data: frames the card sends after answering
  // it (after an overrun) land after the gap marker, not before it.
  void RequestStatus() {
    if (status_in_flight_ || !handle_) return;
    if (!status_) {
      status_ = libusb_alloc_transfer(0);
      libusb_fill_control_setup(status_buf_, protocol::kVendorIn, protocol::kStatus, 0, 0,
                                4);
      libusb_fill_control_transfer(status_, handle_, status_buf_, &UsbAdc::StatusCallback,
                                   this, static_cast<unsigned>(o_.control_timeout_ms));
    }
    status_->dev_handle = handle_;
    if (libusb_submit_transfer(status_) == 0) {
      status_in_flight_ = true;
      ++in_flight_;
    }
  }

  static void LIBUSB_CALL StatusCallback(libusb_transfer* t) {
    static_cast<UsbAdc*>(t->user_data)->StatusDone(t);
  }

  void StatusDone(libusb_transfer* t) {
    status_in_flight_ = false;
    --in_flight_;
    if (t->status == LIBUSB_TRANSFER_NO_DEVICE) return Unplugged();
    if (t->status == LIBUSB_TRANSFER_CANCELLED) return;
    if (t->status != LIBUSB_TRANSFER_COMPLETED || t->actual_length != 4) {
      Event(AdcEvent::Kind::kTransferError,
            std::string("STATUS (vendor request 0x04) failed: ") +
                libusb_error_name(t->status));
      return;
    }
    const protocol::CardStatus st = protocol::DecodeStatus(
        std::span<const uint8_t, 4>(libusb_control_transfer_get_data(t), 4));
    if (st.overrun) {
      ++counters_.overruns;
      Event(AdcEvent::Kind::kOverrun,
            "FIFO overrun (STATUS bit 1), FIFO fill " + std::to_string(st.fifo_fill));
      MarkGap("FIFO overrun");
    }
  }

  static void LIBUSB_CALL Callback(libusb_transfer* t) {
    static_cast<UsbAdc*>(t->user_data)->Completed(t);
  }

  void Completed(libusb_transfer* t) {
    --in_flight_;
    switch (t->status) {
      case LIBUSB_TRANSFER_COMPLETED: {
        ++counters_.transfers;
        counters_.bytes += static_cast<uint64_t>(t->actual_length);
        if (t->actual_length < t->length) ++counters_.short_transfers;
        if (t->actual_length % 2) {
          ++counters_.odd_transfers;
          Event(AdcEvent::Kind::kOddTransfer, "transfer of " +
                                                  std::to_string(t->actual_length) +
                                                  " bytes ends inside a sample");
        }
        if (restart_ || !running_)
          return;  // data between an error and the restart: unaligned
        const size_t got = decoder_.Feed(
            {t->buffer, static_cast<size_t>(t->actual_length)}, &pending_.codes);
        if (got > 0) pending_.at = Timestamp::Now();
        counters_.frames += got;
        break;
      }
      case LIBUSB_TRANSFER_NO_DEVICE:
        Unplugged();
        return;
      case LIBUSB_TRANSFER_CANCELLED:
        return;
      default:
        // Data may be lost with a failed transfer, and with it the frame
        // alignment: mark the gap and restart acquisition, which begins on a
        // frame boundary (protocol.h).
        ++counters_.errors;
        Event(AdcEvent::Kind::kTransferError,
              std::string("bulk transfer on endpoint 0x86: ") +
                  libusb_error_name(t->status) + " (" + std::to_string(t->status) +
                  "); restarting acquisition");
        MarkGap(std::string("transfer error ") + libusb_error_name(t->status));
        restart_ = true;
        return;
    }
    if (running_ && !unplugged_) {
      if (libusb_submit_transfer(t) == 0) {
        ++in_flight_;
      } else {
        Unplugged();
      }
    }
  }

  void Restart() {
    restart_ = false;
    const Status stopped = Stop();
    const Status started = stopped ? Start() : stopped;
    if (!started)
      Event(AdcEvent::Kind::kTransferError, "restart failed: " + started.error());
  }

  void MarkGap(const std::string& why) {
    decoder_.Reset();  // a partial frame before a gap is not to be completed after it
    if (pending_.codes.empty() && pending_.gap_before) {
      pending_.gap_reason += "; " + why;
      return;
    }
    if (!pending_.codes.empty())
      finished_.push_back(std::move(pending_));  // frames before it
    pending_ = AdcBlock();
    pending_.channels = o_.channels();
    pending_.first_frame = counters_.frames;
    pending_.gap_before = true;
    pending_.gap_reason = why;
  }

  void Unplugged() {
    if (unplugged_) return;
    unplugged_ = true;
    ++counters_.unplugs;
    unplugged_at_ = std::chrono::steady_clock::now();
    Event(AdcEvent::Kind::kUnplugged, "the card is gone (LIBUSB_TRANSFER_NO_DEVICE)");
    MarkGap("unplugged");
  }

  void TryReconnect(int timeout_ms) {
    const auto now = std::chrono::steady_clock::now();
    if (now - last_try_ < std::chrono::milliseconds(o_.reconnect_poll_ms)) {
      std::this_thread::sleep_for(
          std::chrono::milliseconds(std::min(timeout_ms, o_.reconnect_poll_ms)));
      return;
    }
    last_try_ = now;
    running_ = false;
    for (libusb_transfer* t : transfers_) libusb_cancel_transfer(t);
    if (status_in_flight_) libusb_cancel_transfer(status_);
    timeval tv{0, 1000};
    libusb_handle_events_timeout_completed(ctx_, &tv, nullptr);
    FreeTransfers();
    Close();
    if (!OpenDevice()) return;
    unplugged_ = false;
    if (Status s = Start(); !s) {
      Event(AdcEvent::Kind::kTransferError, "restart after replug failed: " + s.error());
      Close();
      unplugged_ = true;
      return;
    }
    const double away = std::chrono::duration<double>(now - unplugged_at_).count();
    Event(AdcEvent::Kind::kReconnected,
          "the card is back after " + std::to_string(away).substr(0, 5) + " s");
    pending_.gap_before = true;
    pending_.gap_reason = "unplugged for " + std::to_string(away).substr(0, 5) + " s";
  }

  void Event(AdcEvent::Kind k, std::string detail) {
    if (events_)
      events_->push_back({k, name() + ": " + std::move(detail), Timestamp::Now()});
  }

  void FreeTransfers() {
    if (in_flight_ > 0) return;  // libusb still owns them; freed on the next try
    if (status_) libusb_free_transfer(status_);
    status_ = nullptr;
    for (libusb_transfer* t : transfers_) libusb_free_transfer(t);
    transfers_.clear();
    buffers_.clear();
  }

  void Close() {
    if (!handle_) return;
    libusb_release_interface(handle_, protocol::kInterface);
    libusb_close(handle_);
    handle_ = nullptr;
  }

  libusb_context* ctx_;
  AdcOptions o_;
  FrameDecoder decoder_;
  libusb_device_handle* handle_ = nullptr;
  size_t transfer_bytes_ = 0;
  std::vector<libusb_transfer*> transfers_;
  std::vector<std::vector<uint8_t>> buffers_;
  int in_flight_ = 0;  // bulk and STATUS transfers libusb holds
  libusb_transfer* status_ = nullptr;
  uint8_t status_buf_[LIBUSB_CONTROL_SETUP_SIZE + 4] = {};
  bool status_in_flight_ = false;
  bool running_ = false, unplugged_ = false, restart_ = false;
  uint64_t polls_ = 0;
  AdcBlock pending_;
  std::vector<AdcBlock> finished_;  // blocks closed by a gap, waiting for Poll
  std::vector<AdcEvent>* events_ = nullptr;
  AdcCounters counters_;
  std::chrono::steady_clock::time_point last_try_{}, unplugged_at_{};
};

}  // namespace

Result<std::unique_ptr<AdcDevice>> OpenUsbAdc(const AdcOptions& o) {
  std::string why;
  const std::string who = "adc " + Hex4(o.vid) + ":" + Hex4(o.pid);
  if (!o.IsValid(&why)) return Error(who + ": " + why);
  libusb_context* ctx = nullptr;
  if (const int rc = libusb_init(&ctx); rc != 0)
    return Error(who + ": libusb_init: " + libusb_strerror(rc));
  auto dev = std::make_unique<UsbAdc>(ctx, o);
  if (Status s = dev->OpenDevice(); !s) return Error(s.error());
  return std::unique_ptr<AdcDevice>(std::move(dev));
}

}  // namespace tensorcal::drivers::adc
