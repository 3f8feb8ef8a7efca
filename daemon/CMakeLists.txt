# daemon/: tensorcald, the rig daemon: config, processing path, stream, main.
find_package(spdlog REQUIRED)
add_library(tensorcal_daemon STATIC rig.cc pipeline.cc config.cc stream_server.cc)
target_link_libraries(tensorcal_daemon PUBLIC tensorcal_drivers tensorcal_calib tensorcal_formats
  nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus spdlog::spdlog)

pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
add_executable(tensorcald tensorcald.cc daemon.cc session.cc)
target_link_libraries(tensorcald PRIVATE tensorcal_daemon tensorcal_capture tensorcal_report spdlog::spdlog
  PkgConfig::SYSTEMD CLI11::CLI11)
target_compile_definitions(tensorcald PRIVATE TENSORCAL_VERSION="${PROJECT_VERSION}")
install(TARGETS tensorcald RUNTIME DESTINATION sbin)
