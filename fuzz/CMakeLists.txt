# fuzz/: libFuzzer targets for every parser (clang only). Standalone project:
#   cmake -S fuzz -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ && cmake --build build-fuzz
#   ctest --test-dir build-fuzz        # a short run of each (the test suite does this)
#   bash scripts/fuzz.sh capture 600   # a longer run of one
cmake_minimum_required(VERSION 3.25)
project(tensorcal_fuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "the fuzz targets need clang and libFuzzer: -DCMAKE_CXX_COMPILER=clang++")
endif()
set(ROOT ${CMAKE_CURRENT_SOURCE_DIR}/..)
set(TENSORCAL_FUZZ_SECONDS 15 CACHE STRING "length of each fuzz target's run under CTest")
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(ZLIB REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(PCRE2 REQUIRED IMPORTED_TARGET libpcre2-8)

add_compile_options(-g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
add_link_options(-fsanitize=fuzzer,address,undefined)
include_directories(${ROOT})

add_executable(capture_fuzz capture_fuzz.cc ${ROOT}/capture/capture.cc ${ROOT}/formats/atomic_file.cc)
target_link_libraries(capture_fuzz PRIVATE Eigen3::Eigen ZLIB::ZLIB)
add_executable(tmi_line_fuzz tmi_line_fuzz.cc ${ROOT}/drivers/tmi/line_parser.cc)
target_link_libraries(tmi_line_fuzz PRIVATE PkgConfig::PCRE2)
add_executable(modbus_reply_fuzz modbus_reply_fuzz.cc ${ROOT}/drivers/platform/registers.cc
  ${ROOT}/drivers/adc/protocol.cc)
target_link_libraries(modbus_reply_fuzz PRIVATE Eigen3::Eigen)
add_executable(posture_csv_fuzz posture_csv_fuzz.cc ${ROOT}/formats/csv.cc
  ${ROOT}/formats/posture_csv.cc ${ROOT}/formats/atomic_file.cc)
target_link_libraries(posture_csv_fuzz PRIVATE Eigen3::Eigen)

enable_testing()
# Crash inputs go to build-fuzz/artifacts/ (scripts/fuzz.sh names them), never
# into the working directory.
set(ARTIFACTS ${CMAKE_CURRENT_BINARY_DIR}/artifacts)
file(MAKE_DIRECTORY ${ARTIFACTS})
foreach(t capture tmi_line modbus_reply posture_csv)
  # libFuzzer adds what it finds to the first corpus folder: use a copy.
  file(COPY corpus/${t} DESTINATION ${CMAKE_CURRENT_BINARY_DIR}/corpus)
  add_test(NAME ${t}_fuzz
    COMMAND ${t}_fuzz -max_total_time=${TENSORCAL_FUZZ_SECONDS} -rss_limit_mb=2048
            -artifact_prefix=${ARTIFACTS}/${t}- ${CMAKE_CURRENT_BINARY_DIR}/corpus/${t})
  set_tests_properties(${t}_fuzz PROPERTIES TIMEOUT 300)
endforeach()
