# cli/: the `tensorcal` command.
add_executable(tensorcal tensorcal.cc batch_heap.cc device_tools.cc capture_tools.cc
  survey_tools.cc record_survey.cc targets_tool.cc)
target_link_libraries(tensorcal PRIVATE tensorcal_report tensorcal_capture tensorcal_mqtt
  tensorcal_daemon tensorcal_locate CLI11::CLI11)
target_compile_definitions(tensorcal PRIVATE TENSORCAL_VERSION="${PROJECT_VERSION}")
install(TARGETS tensorcal RUNTIME DESTINATION bin)
