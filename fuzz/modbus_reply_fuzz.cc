// libFuzzer target: decoding the platform's input registers and the card's
// STATUS/CONFIGURE payloads from arbitrary replies.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "drivers/adc/protocol.h"
#include "drivers/platform/registers.h"

using namespace tensorcal::drivers;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 4) return 0;
  platform::RegisterMap map;
  map.high_word_first = data[0] & 1;
  map.actual_base = data[1] % 40;
  map.status_register = map.actual_base + 6 + data[2] % 4;
  map.fault_register = map.status_register + 1 + data[3] % 4;
  std::string why;
  if (!map.IsValid(&why)) return 0;
  std::vector<uint16_t> regs((size - 4) / 2);
  if (!regs.empty()) std::memcpy(regs.data(), data + 4, regs.size() * 2);
  const platform::PlatformState s = platform::DecodeState(regs, map);
  // A decoded state encodes back to registers that decode the same.
  std::vector<uint16_t> again(map.InputCount(), 0);
  platform::EncodeState(s, map, again);
  const platform::PlatformState t = platform::DecodeState(again, map);
  if (t.fault_code != s.fault_code || t.moving != s.moving ||
      (t.attitude_deg - s.attitude_deg).norm() > 1e-6) {
    __builtin_trap();
  }
  // Any bytes decode to a value or an error, never a crash: either is fine here.
  if (!adc::protocol::DecodeConfigure({data, size})) return 0;
  if (size >= 8)
    (void)adc::protocol::DecodeStatus(std::span<const uint8_t, 4>(data + 4, 4));
  return 0;
}
