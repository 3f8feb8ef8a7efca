# formats/: the files of docs/formats.md and the simulation scenario TOML.
add_library(tensorcal_formats STATIC
  atomic_file.cc calibration_json.cc corrected_csv.cc csv.cc html_text.cc key_table.cc
  posture_csv.cc
  quality_gates_toml.cc scenario_toml.cc
  stream_json.cc targets_file.cc)
target_link_libraries(tensorcal_formats PUBLIC tensorcal_calib tensorcal_locate tensorcal_sim
  nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus)
target_compile_definitions(tensorcal_formats PRIVATE
  TENSORCAL_VERSION="${PROJECT_VERSION}")
