// libFuzzer target: the capture reader must survive any bytes (a damaged card,
// a torn write) without crashing, and read the same records twice.
#include <cstddef>
#include <cstdint>
#include <string>

#include "capture/capture.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string bytes(reinterpret_cast<const char*>(data), size);
  auto r = tensorcal::capture::CaptureReader::FromBytes(bytes, "fuzz");
  if (!r) return 0;
  size_t n = 0;
  while (auto rec = (*r)->Next()) {
    ++n;
    // Whatever decodes must encode back to a record that decodes the same.
    const std::string again = tensorcal::capture::EncodeRecord(*rec);
    size_t used = 0;
    std::string why;
    auto back = tensorcal::capture::DecodeRecord(again, &used, &why);
    if (!back || used != again.size() || back->text != rec->text ||
        back->adc.codes != rec->adc.codes) {
      __builtin_trap();
    }
  }
  return n > 1000000 ? 1 : 0;
}
