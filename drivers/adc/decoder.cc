// Bulk-transfer bytes to whole frames of codes, and codes to nT.
#include "drivers/adc/decoder.h"

#include <bit>
#include <cstring>

namespace tensorcal::drivers::adc {

static_assert(std::endian::native == std::endian::little,
              "the card's codes are little-endian; add a byte swap for this host");

size_t FrameDecoder::Feed(std::span<const uint8_t> bytes, std::vector<uint16_t>* codes) {
  size_t frames = 0;
  const size_t per = frame_bytes_ / 2;
  if (carried_ > 0) {  // finish the frame the last transfer started
    const size_t take = std::min(frame_bytes_ - carried_, bytes.size());
    std::memcpy(carry_ + carried_, bytes.data(), take);
    carried_ += take;
    bytes = bytes.subspan(take);
    if (carried_ < frame_bytes_) return 0;
    const size_t at = codes->size();
    codes->resize(at + per);
    std::memcpy(codes->data() + at, carry_, frame_bytes_);
    carried_ = 0;
    ++frames;
  }
  const size_t whole = bytes.size() / frame_bytes_;
  if (whole > 0) {
    const size_t at = codes->size();
    codes->resize(at + whole * per);
    std::memcpy(codes->data() + at, bytes.data(), whole * frame_bytes_);
    frames += whole;
  }
  const size_t tail = bytes.size() - whole * frame_bytes_;
  std::memcpy(carry_, bytes.data() + whole * frame_bytes_, tail);
  carried_ = tail;
  return frames;
}

}  // namespace tensorcal::drivers::adc
