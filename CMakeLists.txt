# tensorcal: acquisition and calibration daemon for magnetic gradient tensor rigs.
cmake_minimum_required(VERSION 3.25)
project(tensorcal VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(TENSORCAL_WERROR "Treat warnings as errors (CI sets this)" OFF)
option(TENSORCAL_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(TENSORCAL_BUILD_TESTS "Build the GoogleTest suite" ON)
option(TENSORCAL_BUILD_BENCH "Build the Google Benchmark programs" ON)

add_compile_options(-Wall -Wextra)
if(TENSORCAL_WERROR)
  add_compile_options(-Werror)
endif()
if(TENSORCAL_SANITIZE)
  # -fno-sanitize-recover: undefined behaviour fails the test that meets it
  # instead of printing a line no one reads.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all
    -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=all)
  # GCC 12's flow analysis sees the sanitizers' shadow checks as paths where a
  # moved-from std::vector inside an optional is "maybe uninitialized" (it is
  # not: model_test's Scenario::temperature assignment). The normal build keeps
  # the warning as an error, so a real one is still caught there.
  add_compile_options(-Wno-maybe-uninitialized)
endif()

# Every dependency is a Debian 12 package (scripts/deps.sh installs them).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres 2.0 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(tomlplusplus 3 REQUIRED)
find_package(CLI11 2 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)

add_subdirectory(calib)
add_subdirectory(locate)
add_subdirectory(sim)
add_subdirectory(formats)
add_subdirectory(report)
add_subdirectory(drivers)
add_subdirectory(rig)
add_subdirectory(capture)
add_subdirectory(daemon)
add_subdirectory(console)  # tensorcal console, the web page (docs/console.md)
add_subdirectory(cli)
add_subdirectory(systemd)
add_subdirectory(packaging)  # man pages, docs, the Debian package

if(TENSORCAL_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(TENSORCAL_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
