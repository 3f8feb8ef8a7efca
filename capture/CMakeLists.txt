# capture/: the raw capture file (docs/capture-format.md) and the replay backends.
find_package(ZLIB REQUIRED)
add_library(tensorcal_capture STATIC capture.cc replay.cc)
target_link_libraries(tensorcal_capture PUBLIC tensorcal_rig tensorcal_drivers tensorcal_formats
  PRIVATE ZLIB::ZLIB nlohmann_json::nlohmann_json)
