// libFuzzer target: the magnetometer's line framing and the three parsers must
// survive any bytes a serial line can carry.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "drivers/tmi/line_parser.h"

using namespace tensorcal::drivers::tmi;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static auto gsm = LineParser::Create({});
  static auto g882 = [] {
    ParserOptions o;
    o.format = LineFormat::kG882;
    return LineParser::Create(o);
  }();
  static auto regex = [] {
    ParserOptions o;
    o.format = LineFormat::kRegex;
    o.regex = R"(^(?<time>\d{6}(\.\d)?)\s+(?<field>[0-9.]+)\s+(?<quality>\d+)$)";
    return LineParser::Create(o);
  }();
  LineFramer framer(64);
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  for (const auto& line : framer.Feed(bytes)) {
    for (const auto* p : {&gsm, &g882, &regex}) {
      const TmiParse r = (**p)->Parse(line);
      if (r.outcome == ParseOutcome::kReading &&
          !(r.line.field_nT >= 15000 && r.line.field_nT <= 120000)) {
        __builtin_trap();  // a reading outside the plausible range got through
      }
    }
  }
  return 0;
}
