# tests/: GoogleTest suites, run by CTest.
include(GoogleTest)

add_library(tensorcal_testing INTERFACE)
target_link_libraries(tensorcal_testing INTERFACE tensorcal_formats GTest::gtest_main
  GTest::gmock)
target_compile_definitions(tensorcal_testing INTERFACE
  TENSORCAL_CLI="$<TARGET_FILE:tensorcal>"
  TENSORCAL_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")

foreach(name model residuals reference calibration paper generalization joint formats cli report
    temperature tmi device_tools platform capture replay config stream daemon csv rig parts
    degenerate)
  add_executable(${name}_test ${name}_test.cc)
  target_link_libraries(${name}_test PRIVATE tensorcal_testing)
  gtest_discover_tests(${name}_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()
add_dependencies(cli_test tensorcal)
add_dependencies(degenerate_test tensorcal)
add_dependencies(csv_test tensorcal)
add_dependencies(report_test tensorcal)
add_dependencies(device_tools_test tensorcal tensorcald)
target_compile_definitions(device_tools_test PRIVATE TENSORCALD="$<TARGET_FILE:tensorcald>")
find_package(PNG REQUIRED)
target_link_libraries(report_test PRIVATE tensorcal_report PNG::PNG)
target_link_libraries(tmi_test PRIVATE tensorcal_drivers PkgConfig::MODBUS)
find_package(ZLIB REQUIRED)
target_link_libraries(capture_test PRIVATE tensorcal_capture ZLIB::ZLIB)
target_link_libraries(replay_test PRIVATE tensorcal_capture)
target_link_libraries(rig_test PRIVATE tensorcal_rig)
target_link_libraries(parts_test PRIVATE tensorcal_daemon PkgConfig::MODBUS)
target_link_libraries(config_test PRIVATE tensorcal_daemon)
target_link_libraries(stream_test PRIVATE tensorcal_daemon)
# The stream server in a child process with few file descriptors.
add_executable(stream_fd_probe stream_fd_probe.cc)
if(TENSORCAL_SANITIZE)
  # UBSan's vptr check reads a vtable only after proving it readable by writing
  # it into a pipe (sanitizer_common's IsAccessibleMemoryRange), so in a process
  # with no free descriptor, the state this probe exists for, every virtual call
  # is reported as "invalid vptr" (the server's EMFILE warning, through spdlog).
  # The probe therefore gets its own stream server built without that one check;
  # every other check stays, and the rest of the suite keeps vptr.
  target_sources(stream_fd_probe PRIVATE ${PROJECT_SOURCE_DIR}/daemon/stream_server.cc)
  target_compile_options(stream_fd_probe PRIVATE -fno-sanitize=vptr)
endif()
target_link_libraries(stream_fd_probe PRIVATE tensorcal_daemon)
add_dependencies(stream_test stream_fd_probe)
target_compile_definitions(stream_test PRIVATE STREAM_FD_PROBE="$<TARGET_FILE:stream_fd_probe>")
add_dependencies(daemon_test tensorcald tensorcal)
target_link_libraries(daemon_test PRIVATE tensorcal_capture)
target_compile_definitions(daemon_test PRIVATE TENSORCALD="$<TARGET_FILE:tensorcald>"
  TENSORCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_definitions(config_test PRIVATE TENSORCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TENSORCALD="$<TARGET_FILE:tensorcald>")
add_dependencies(config_test tensorcald)
# The output table with the example row of docs/extending.md linked in.
add_executable(sink_table_test sink_table_test.cc extending/example_sink.cc)
target_link_libraries(sink_table_test PRIVATE tensorcal_testing tensorcal_daemon)
gtest_discover_tests(sink_table_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
# The method table with the example row of docs/extending.md linked in.
add_executable(method_table_test method_table_test.cc extending/example_method.cc)
target_link_libraries(method_table_test PRIVATE tensorcal_testing)
gtest_discover_tests(method_table_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
# Through a real tensorcald on the simulated rig: session errors, reload key by key.
foreach(name session reload)
  add_executable(${name}_test ${name}_test.cc)
  target_link_libraries(${name}_test PRIVATE tensorcal_testing tensorcal_daemon)
  gtest_discover_tests(${name}_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  add_dependencies(${name}_test tensorcald)
  target_compile_definitions(${name}_test PRIVATE TENSORCALD="$<TARGET_FILE:tensorcald>")
endforeach()
add_dependencies(replay_test tensorcal)
add_dependencies(parts_test tensorcal)  # replays the in-process daemon's capture
target_link_libraries(platform_test PRIVATE tensorcal_drivers PkgConfig::MODBUS)

# locate/: target detection and dipole fits on synthetic lawnmower surveys.
add_executable(locate_test locate_test.cc)
target_link_libraries(locate_test PRIVATE tensorcal_testing tensorcal_locate)
gtest_discover_tests(locate_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# The GNSS kind: the position track, the simulated survey, the TPV record, and
# a real gpsd fed by gpsfake (skipped only when gpsfake is missing); then the
# daemon with [gnss] gpsd and sim, forked and in-process.
foreach(name gnss gnss_daemon)
  add_executable(${name}_test ${name}_test.cc)
  target_link_libraries(${name}_test PRIVATE tensorcal_testing tensorcal_daemon
    tensorcal_capture tensorcal_rig)
  gtest_discover_tests(${name}_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS gnss)
endforeach()
add_dependencies(gnss_daemon_test tensorcald tensorcal)
target_compile_definitions(gnss_daemon_test PRIVATE TENSORCALD="$<TARGET_FILE:tensorcald>")

# The MQTT sink against a real mosquitto broker; one test keeps it away for 30 s.
add_executable(mqtt_test mqtt_test.cc)
target_link_libraries(mqtt_test PRIVATE tensorcal_testing tensorcal_daemon tensorcal_rig)
add_dependencies(mqtt_test tensorcal)
gtest_discover_tests(mqtt_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS mqtt)
# tensorcald publishing to a real broker.
add_executable(mqtt_daemon_test mqtt_daemon_test.cc)
target_link_libraries(mqtt_daemon_test PRIVATE tensorcal_testing tensorcal_mqtt)
add_dependencies(mqtt_daemon_test tensorcald)
target_compile_definitions(mqtt_daemon_test PRIVATE TENSORCALD="$<TARGET_FILE:tensorcald>")
gtest_discover_tests(mqtt_daemon_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120 LABELS mqtt)

# The ADC driver against a card emulated at the usbdevfs level: umockdev's
# preload library must be in the process, so CTest runs it under umockdev-wrapper.
pkg_check_modules(UMOCKDEV IMPORTED_TARGET umockdev-1.0)
find_program(UMOCKDEV_WRAPPER umockdev-wrapper)
if(UMOCKDEV_FOUND AND UMOCKDEV_WRAPPER)
  add_executable(adc_usb_test adc_usb_test.cc usb_card_emulator.cc)
  target_link_libraries(adc_usb_test PRIVATE tensorcal_testing tensorcal_drivers PkgConfig::UMOCKDEV)
  set(umockdev_run ${UMOCKDEV_WRAPPER})
  if(TENSORCAL_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # umockdev-wrapper puts its preload library first in LD_PRELOAD, and GCC's
    # shared ASan runtime then aborts ("ASan runtime does not come first"):
    # it must be loaded before any library that can intercept or allocate. So
    # the sanitizer build preloads both itself, ASan first. umockdev still sees
    # every call it fakes: ASan's interceptors forward to the next definition,
    # umockdev's, which forwards to libc (each through dlsym(RTLD_NEXT)).
    execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libasan.so
      OUTPUT_VARIABLE asan_runtime OUTPUT_STRIP_TRAILING_WHITESPACE)
    file(REAL_PATH "${asan_runtime}" asan_runtime)
    set(umockdev_run env LD_PRELOAD=${asan_runtime}:libumockdev-preload.so.0)
  endif()
  set_target_properties(adc_usb_test PROPERTIES CROSSCOMPILING_EMULATOR "${umockdev_run}")
  gtest_discover_tests(adc_usb_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
else()
  message(WARNING "umockdev not found: the USB ADC tests are not built (apt-get install libumockdev-dev umockdev)")
endif()

# cmake --install puts every file in place, and systemd accepts the unit.
add_test(NAME Install.PutsEveryFileInPlaceAndTheUnitVerifies
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_install.sh ${CMAKE_BINARY_DIR})
set_tests_properties(Install.PutsEveryFileInPlaceAndTheUnitVerifies PROPERTIES
  PASS_REGULAR_EXPRESSION "install ok" TIMEOUT 120)

# The manual pages (packaging/) hold every option and key, and man renders them
# without a warning.
add_test(NAME Man.PagesHoldEveryOptionAndKeyAndRenderClean
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_man_pages.sh ${CMAKE_BINARY_DIR}
          ${PROJECT_SOURCE_DIR})
set_tests_properties(Man.PagesHoldEveryOptionAndKeyAndRenderClean PROPERTIES
  PASS_REGULAR_EXPRESSION "man pages ok" TIMEOUT 120)

# The Python client's pytest suite (clients/python), against these binaries. The
# Debian interpreter by default: its python3-numpy, -pandas, -netcdf4 and -pytest
# are the client's test dependencies. Skipped (77) only without numpy or pandas.
if(EXISTS /usr/bin/python3)
  set(_tensorcal_python /usr/bin/python3)
else()
  find_package(Python3 COMPONENTS Interpreter REQUIRED)
  set(_tensorcal_python ${Python3_EXECUTABLE})
endif()
set(TENSORCAL_PYTHON ${_tensorcal_python} CACHE FILEPATH "python3 for the client's tests")
add_test(NAME PythonClient
  COMMAND ${TENSORCAL_PYTHON} ${PROJECT_SOURCE_DIR}/clients/python/run_tests.py
          --tensorcal $<TARGET_FILE:tensorcal> --tensorcald $<TARGET_FILE:tensorcald>)
set_tests_properties(PythonClient PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)

# The NetCDF-CF survey files (docs/netcdf.md), read back by Python's netCDF4 (Debian
# python3-netcdf4): replay's files against its NDJSON and CSV (pytest), the
# writer's frames and the daemon's sink killed by SIGKILL (GoogleTest).
add_test(NAME NetcdfFiles
  COMMAND ${TENSORCAL_PYTHON} -m pytest -q -p no:cacheprovider
          ${CMAKE_CURRENT_SOURCE_DIR}/netcdf/test_netcdf_files.py)
set_tests_properties(NetcdfFiles PROPERTIES TIMEOUT 600
  ENVIRONMENT "TENSORCAL_CLI=$<TARGET_FILE:tensorcal>;PYTHONDONTWRITEBYTECODE=1")
add_executable(netcdf_test netcdf_test.cc)
target_link_libraries(netcdf_test PRIVATE tensorcal_testing tensorcal_rig)
add_dependencies(netcdf_test tensorcald tensorcal)
target_compile_definitions(netcdf_test PRIVATE TENSORCALD="$<TARGET_FILE:tensorcald>"
  TENSORCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TENSORCAL_PYTHON="${TENSORCAL_PYTHON}")
gtest_discover_tests(netcdf_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# The unit's hardening, as systemd scores it.
add_test(NAME Unit.HardeningExposureIsAtMost2_5
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_unit_security.sh
    ${CMAKE_BINARY_DIR}/systemd/tensorcald.service)
set_tests_properties(Unit.HardeningExposureIsAtMost2_5 PROPERTIES
  SKIP_RETURN_CODE 77 PASS_REGULAR_EXPRESSION "≤ 2.5" TIMEOUT 60)
# drivers/template/: a new backend touches its file, its registry row and its test.
add_test(NAME Drivers.EveryBackendOpensThroughTheRegistry
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_backend_dispatch.sh ${PROJECT_SOURCE_DIR})
# The repository stands alone (docs/spec.md): scripts/check-pointers.py catches a
# pointer outside it, an issue number, or a docs page or section that is not there.
add_test(NAME Docs.NoPointerLeavesTheRepositoryAndEverySectionNamedExists
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_pointers_test.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(Docs.NoPointerLeavesTheRepositoryAndEverySectionNamedExists
  PROPERTIES PASS_REGULAR_EXPRESSION "pointers ok" TIMEOUT 60)

# Buried targets through the CLI: record-sim --config, replay to NetCDF, targets.
add_executable(targets_test targets_test.cc)
target_link_libraries(targets_test PRIVATE tensorcal_testing tensorcal_rig tensorcal_locate
  PkgConfig::NETCDF)
target_compile_definitions(targets_test PRIVATE TENSORCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(targets_test tensorcal)
gtest_discover_tests(targets_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS targets)
# The chain's accuracy over random rigs and surveys, the bound beside (docs/accuracy.md).
add_executable(locate_accuracy_test locate_accuracy_test.cc)
target_link_libraries(locate_accuracy_test PRIVATE tensorcal_testing tensorcal_locate)
gtest_discover_tests(locate_accuracy_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600
  LABELS targets)
# Targets live: a forked tensorcald, a real broker, and the replay of its capture.
add_executable(targets_daemon_test targets_daemon_test.cc)
target_link_libraries(targets_daemon_test PRIVATE tensorcal_testing tensorcal_mqtt
  tensorcal_locate)
add_dependencies(targets_daemon_test tensorcald tensorcal)
target_compile_definitions(targets_daemon_test PRIVATE TENSORCALD="$<TARGET_FILE:tensorcald>")
gtest_discover_tests(targets_daemon_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300
  LABELS targets)
# The operator's console: a forked tensorcald, the console's process, headless
# Chromium, real HTTP requests and a real broker (docs/console.md).
add_executable(console_test console_test.cc)
target_link_libraries(console_test PRIVATE tensorcal_testing tensorcal_mqtt PkgConfig::HTTPLIB
  PNG::PNG)
add_dependencies(console_test tensorcald tensorcal)
target_compile_definitions(console_test PRIVATE TENSORCALD="$<TARGET_FILE:tensorcald>"
  TENSORCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Chromium takes what CPU it finds: CTest counts each of these tests as four of
# the others (scripts/test.sh runs four per core), so a browser never shares
# two cores with more than one other browser and a few waiting tests.
gtest_discover_tests(console_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600
  LABELS console PROCESSORS 4)
