# daemon/sinks/: outputs of tensorcald beyond the TCP stream (daemon/sink.h).
pkg_check_modules(MOSQUITTO REQUIRED IMPORTED_TARGET libmosquitto)
find_package(ZLIB REQUIRED)
add_library(tensorcal_mqtt STATIC mqtt_sink.cc mqtt_client.cc mqtt_options.cc
  mqtt_credentials.cc disk_queue.cc)
target_link_libraries(tensorcal_mqtt PUBLIC tensorcal_formats tomlplusplus::tomlplusplus
  PkgConfig::MOSQUITTO PRIVATE spdlog::spdlog ZLIB::ZLIB Threads::Threads)
add_library(tensorcal_netcdf_sink STATIC netcdf_sink.cc)
target_link_libraries(tensorcal_netcdf_sink PUBLIC tensorcal_rig tensorcal_formats
  PRIVATE spdlog::spdlog Threads::Threads)
