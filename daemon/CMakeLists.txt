# daemon/: tensorcald, the rig daemon, as parts (daemon.h lists them) in one
# library so tests build each in-process; tensorcald.cc is only its main.
find_package(spdlog REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
add_library(tensorcal_daemon STATIC config.cc stream_server.cc session.cc
  status_board.cc fan_out.cc stream_sink.cc file_sink.cc rotating_capture.cc device_set.cc
  session_manager.cc reload_plan.cc observed_platform.cc time_status.cc daemon.cc
  target_finder.cc sink_table.cc)
target_link_libraries(tensorcal_daemon PUBLIC tensorcal_capture tensorcal_rig tensorcal_drivers
  tensorcal_calib tensorcal_formats tensorcal_report nlohmann_json::nlohmann_json
  tomlplusplus::tomlplusplus spdlog::spdlog tensorcal_mqtt tensorcal_netcdf_sink PRIVATE PkgConfig::SYSTEMD)
target_compile_definitions(tensorcal_daemon PRIVATE TENSORCAL_VERSION="${PROJECT_VERSION}")

add_executable(tensorcald tensorcald.cc key_manual.cc)
target_link_libraries(tensorcald PRIVATE tensorcal_daemon tensorcal_cli_manual CLI11::CLI11)
target_compile_definitions(tensorcald PRIVATE TENSORCAL_VERSION="${PROJECT_VERSION}")
install(TARGETS tensorcald RUNTIME DESTINATION sbin)
add_subdirectory(sinks)
