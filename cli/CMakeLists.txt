# cli/: the `tensorcal` command.
# Manual pages from a CLI11 App (tensorcal --man, and tensorcald's too).
add_library(tensorcal_cli_manual STATIC cli_manual.cc)
target_include_directories(tensorcal_cli_manual PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tensorcal_cli_manual PUBLIC CLI11::CLI11)
add_executable(tensorcal tensorcal.cc batch_heap.cc device_tools.cc capture_tools.cc
  survey_tools.cc record_survey.cc targets_tool.cc console_tool.cc)
target_link_libraries(tensorcal PRIVATE tensorcal_report tensorcal_capture tensorcal_mqtt
  tensorcal_daemon tensorcal_locate tensorcal_console tensorcal_cli_manual CLI11::CLI11)
target_compile_definitions(tensorcal PRIVATE TENSORCAL_VERSION="${PROJECT_VERSION}")
install(TARGETS tensorcal RUNTIME DESTINATION bin)
