# rig/: what the processing path needs, below capture/ and daemon/: the rig's
# configuration, codes -> nT -> calibration -> tensor, the stream's lines, and
# the NetCDF-CF survey file (libnetcdf, Debian libnetcdf-dev).
pkg_check_modules(NETCDF REQUIRED IMPORTED_TARGET GLOBAL netcdf)
add_library(tensorcal_rig STATIC rig_config.cc calibration_id.cc processor.cc json_writer.cc lines.cc
  netcdf_writer.cc tensor_csv.cc survey_track.cc position_track.cc target_chain.cc)
target_link_libraries(tensorcal_rig PUBLIC tensorcal_drivers tensorcal_calib tensorcal_formats
  PRIVATE nlohmann_json::nlohmann_json PkgConfig::NETCDF)
