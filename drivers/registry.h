// The backends of each device kind, by the names the config uses. A backend
// that was compiled out still has its entry, so the user is told "driver usb for
// the adc is not compiled in (needs libusb-1.0)" rather than "unknown driver".
#pragma once

#include <span>
#include <string>
#include <string_view>

#include "common/result.h"

namespace tensorcal::drivers {

enum class Kind { kAdc, kPlatform, kTmi };

struct Backend {
  Kind kind;
  std::string_view name;   // as in the config: driver = "usb"
  bool built;              // false: compiled out (a library was missing)
  std::string_view what;   // one line for `--help` and errors
  std::string_view needs;  // what building it requires
};

std::string_view KindName(Kind k);
std::span<const Backend> Backends();
// Ok when `name` is a built backend of `kind`; otherwise why not, in words.
Status CheckBackend(Kind kind, std::string_view name);

}  // namespace tensorcal::drivers
