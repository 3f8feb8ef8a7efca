# daemon/: the rig daemon's parts (for now the processing path it shares with
# `tensorcal replay`).
add_library(tensorcal_daemon STATIC rig.cc pipeline.cc config.cc stream_server.cc)
target_link_libraries(tensorcal_daemon PUBLIC tensorcal_drivers tensorcal_calib tensorcal_formats
  nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus)
