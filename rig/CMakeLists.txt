# rig/: what the processing path needs, below capture/ and daemon/: the rig's
# configuration, codes -> nT -> calibration -> tensor, and the stream's lines.
add_library(tensorcal_rig STATIC rig_config.cc processor.cc json_writer.cc lines.cc)
target_link_libraries(tensorcal_rig PUBLIC tensorcal_drivers tensorcal_calib tensorcal_formats
  PRIVATE nlohmann_json::nlohmann_json)
