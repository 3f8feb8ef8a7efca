// The entry points of backends that were compiled out: they say so, by name.
#include "drivers/adc/adc.h"
#include "drivers/gnss/gnss.h"
#include "drivers/platform/platform.h"
#include "drivers/platform/sim_platform.h"
#include "drivers/registry.h"
#include "drivers/tmi/modbus_tmi.h"

namespace tensorcal::drivers {

#if !TENSORCAL_HAVE_LIBUSB
Result<std::unique_ptr<adc::AdcDevice>> adc::OpenUsbAdc(const AdcOptions&) {
  return Error(CheckBackend(Kind::kAdc, "usb").error());
}
#endif

#if !TENSORCAL_HAVE_LIBMODBUS
Result<std::unique_ptr<platform::Platform>> platform::OpenModbusPlatform(
    const PlatformOptions&) {
  return Error(CheckBackend(Kind::kPlatform, "modbus").error());
}
Result<std::unique_ptr<platform::SimPlatform>> platform::SimPlatform::Create(
    const SimPlatformOptions&) {
  return Error(CheckBackend(Kind::kPlatform, "sim").error());
}
Result<std::unique_ptr<tmi::TmiSource>> tmi::OpenModbusTmi(const ModbusTmiOptions&) {
  return Error(CheckBackend(Kind::kTmi, "modbus").error());
}
#endif

#if !TENSORCAL_HAVE_LIBGPS
Result<std::unique_ptr<gnss::GnssSource>> gnss::OpenGpsd(const GpsdOptions&) {
  return Error(CheckBackend(Kind::kGnss, "gpsd").error());
}
#endif

}  // namespace tensorcal::drivers
