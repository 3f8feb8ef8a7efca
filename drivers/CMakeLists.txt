# drivers/: one folder per device kind, each a small interface with its real and
# simulated backends; registry.cc names them all. A backend whose library is
# missing is compiled out and says so by name (stubs.cc).
pkg_check_modules(PCRE2 REQUIRED IMPORTED_TARGET GLOBAL libpcre2-8)
pkg_check_modules(MODBUS IMPORTED_TARGET GLOBAL libmodbus)
pkg_check_modules(LIBUSB IMPORTED_TARGET GLOBAL libusb-1.0)
pkg_check_modules(LIBGPS IMPORTED_TARGET GLOBAL libgps)

add_library(tensorcal_drivers STATIC registry.cc stubs.cc
  tmi/line_parser.cc tmi/serial_tmi.cc tmi/sim_tmi.cc
  platform/registers.cc platform/manual_platform.cc
  adc/adc_options.cc adc/protocol.cc adc/decoder.cc adc/sim_adc.cc
  gnss/gnss.cc gnss/sim_gnss.cc)
target_link_libraries(tensorcal_drivers PUBLIC tensorcal_calib tensorcal_sim tensorcal_formats
  Threads::Threads
  PRIVATE PkgConfig::PCRE2)
option(TENSORCAL_USB "Build the usb ADC driver (needs libusb-1.0)" ON)
option(TENSORCAL_MODBUS "Build the Modbus drivers (needs libmodbus)" ON)
option(TENSORCAL_GPSD "Build the gpsd GNSS driver (needs libgps)" ON)
if(TENSORCAL_USB AND LIBUSB_FOUND)
  target_sources(tensorcal_drivers PRIVATE adc/usb_adc.cc)
  target_link_libraries(tensorcal_drivers PRIVATE PkgConfig::LIBUSB)
  target_compile_definitions(tensorcal_drivers PRIVATE TENSORCAL_HAVE_LIBUSB=1)
else()
  message(WARNING "the usb ADC driver is compiled out (TENSORCAL_USB=OFF or no libusb-1.0)")
endif()
if(TENSORCAL_MODBUS AND MODBUS_FOUND)
  target_sources(tensorcal_drivers PRIVATE platform/modbus_platform.cc platform/sim_platform.cc
    tmi/modbus_tmi.cc)
  target_link_libraries(tensorcal_drivers PRIVATE PkgConfig::MODBUS)
  target_compile_definitions(tensorcal_drivers PRIVATE TENSORCAL_HAVE_LIBMODBUS=1)
else()
  message(WARNING "the Modbus drivers are compiled out (TENSORCAL_MODBUS=OFF or no libmodbus)")
endif()
if(TENSORCAL_GPSD AND LIBGPS_FOUND)
  target_sources(tensorcal_drivers PRIVATE gnss/gpsd_gnss.cc)
  target_link_libraries(tensorcal_drivers PRIVATE PkgConfig::LIBGPS)
  target_compile_definitions(tensorcal_drivers PRIVATE TENSORCAL_HAVE_LIBGPS=1)
else()
  message(WARNING "the gpsd GNSS driver is compiled out (TENSORCAL_GPSD=OFF or no libgps)")
endif()
