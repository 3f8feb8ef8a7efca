# tests/: GoogleTest suites, run by CTest.
include(GoogleTest)

add_library(tensorcal_testing INTERFACE)
target_link_libraries(tensorcal_testing INTERFACE tensorcal_formats GTest::gtest_main
  GTest::gmock)
target_compile_definitions(tensorcal_testing INTERFACE
  TENSORCAL_CLI="$<TARGET_FILE:tensorcal>"
  TENSORCAL_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")

foreach(name model residuals reference calibration paper generalization formats cli report
    tmi device_tools platform capture replay config stream daemon)
  add_executable(${name}_test ${name}_test.cc)
  target_link_libraries(${name}_test PRIVATE tensorcal_testing)
  gtest_discover_tests(${name}_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()
add_dependencies(cli_test tensorcal)
add_dependencies(report_test tensorcal)
add_dependencies(device_tools_test tensorcal)
find_package(PNG REQUIRED)
target_link_libraries(report_test PRIVATE tensorcal_report PNG::PNG)
target_link_libraries(tmi_test PRIVATE tensorcal_drivers PkgConfig::MODBUS)
target_link_libraries(capture_test PRIVATE tensorcal_capture)
target_link_libraries(replay_test PRIVATE tensorcal_capture)
target_link_libraries(config_test PRIVATE tensorcal_daemon)
target_link_libraries(stream_test PRIVATE tensorcal_daemon)
add_dependencies(daemon_test tensorcald tensorcal)
target_compile_definitions(daemon_test PRIVATE TENSORCALD="$<TARGET_FILE:tensorcald>"
  TENSORCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_definitions(config_test PRIVATE TENSORCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TENSORCALD="$<TARGET_FILE:tensorcald>")
add_dependencies(config_test tensorcald)
# Through a real tensorcald on the simulated rig: session errors, reload key by key.
foreach(name session reload)
  add_executable(${name}_test ${name}_test.cc)
  target_link_libraries(${name}_test PRIVATE tensorcal_testing tensorcal_daemon)
  gtest_discover_tests(${name}_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  add_dependencies(${name}_test tensorcald)
  target_compile_definitions(${name}_test PRIVATE TENSORCALD="$<TARGET_FILE:tensorcald>")
endforeach()
add_dependencies(replay_test tensorcal)
target_link_libraries(platform_test PRIVATE tensorcal_drivers PkgConfig::MODBUS)

# The ADC driver against a card emulated at the usbdevfs level: umockdev's
# preload library must be in the process, so CTest runs it under umockdev-wrapper.
pkg_check_modules(UMOCKDEV IMPORTED_TARGET umockdev-1.0)
find_program(UMOCKDEV_WRAPPER umockdev-wrapper)
if(UMOCKDEV_FOUND AND UMOCKDEV_WRAPPER)
  add_executable(adc_usb_test adc_usb_test.cc usb_card_emulator.cc)
  target_link_libraries(adc_usb_test PRIVATE tensorcal_testing tensorcal_drivers PkgConfig::UMOCKDEV)
  set_target_properties(adc_usb_test PROPERTIES CROSSCOMPILING_EMULATOR ${UMOCKDEV_WRAPPER})
  gtest_discover_tests(adc_usb_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
else()
  message(WARNING "umockdev not found: the USB ADC tests are not built (apt-get install libumockdev-dev umockdev)")
endif()

# cmake --install puts every file in place, and systemd accepts the unit.
add_test(NAME Install.PutsEveryFileInPlaceAndTheUnitVerifies
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_install.sh ${CMAKE_BINARY_DIR})
set_tests_properties(Install.PutsEveryFileInPlaceAndTheUnitVerifies PROPERTIES
  PASS_REGULAR_EXPRESSION "install ok" TIMEOUT 120)
