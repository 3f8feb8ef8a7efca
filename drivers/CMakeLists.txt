# drivers/: one folder per device kind, each a small interface with its real and
# simulated backends.
pkg_check_modules(PCRE2 REQUIRED IMPORTED_TARGET libpcre2-8)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET GLOBAL libmodbus)
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET GLOBAL libusb-1.0)

add_library(tensorcal_drivers STATIC
  tmi/line_parser.cc tmi/serial_tmi.cc tmi/sim_tmi.cc tmi/modbus_tmi.cc
  platform/registers.cc platform/modbus_platform.cc platform/sim_platform.cc
  platform/manual_platform.cc
  adc/protocol.cc adc/decoder.cc adc/usb_adc.cc adc/sim_adc.cc)
target_link_libraries(tensorcal_drivers PUBLIC tensorcal_calib tensorcal_sim Threads::Threads
  PRIVATE PkgConfig::PCRE2 PkgConfig::MODBUS PkgConfig::LIBUSB)
