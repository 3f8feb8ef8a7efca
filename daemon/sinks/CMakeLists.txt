# daemon/sinks/: outputs of tensorcald beyond the TCP stream (daemon/sink.h).
pkg_check_modules(MOSQUITTO REQUIRED IMPORTED_TARGET libmosquitto)
find_package(ZLIB REQUIRED)
add_library(tensorcal_mqtt STATIC mqtt_sink.cc disk_queue.cc)
target_link_libraries(tensorcal_mqtt PUBLIC tensorcal_formats tomlplusplus::tomlplusplus
  PkgConfig::MOSQUITTO PRIVATE spdlog::spdlog ZLIB::ZLIB Threads::Threads)
