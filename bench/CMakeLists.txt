# bench/: Google Benchmark programs; figures go to docs/performance.md.
add_executable(calibration_bench calibration_bench.cc)
target_link_libraries(calibration_bench PRIVATE tensorcal_formats benchmark::benchmark)
# BM_Scenario reads the scenario files of config/.
target_compile_definitions(calibration_bench
                           PRIVATE TENSORCAL_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
add_executable(drivers_bench drivers_bench.cc)
target_link_libraries(drivers_bench PRIVATE tensorcal_capture benchmark::benchmark)
add_executable(daemon_bench daemon_bench.cc)
target_link_libraries(daemon_bench PRIVATE tensorcal_daemon benchmark::benchmark)
add_executable(csv_bench csv_bench.cc)
target_link_libraries(csv_bench PRIVATE tensorcal_formats benchmark::benchmark)
add_executable(mqtt_bench mqtt_bench.cc)
target_link_libraries(mqtt_bench PRIVATE tensorcal_mqtt tensorcal_daemon benchmark::benchmark)
add_executable(netcdf_bench netcdf_bench.cc)
target_link_libraries(netcdf_bench PRIVATE tensorcal_daemon benchmark::benchmark)
add_executable(locate_bench locate_bench.cc)
target_link_libraries(locate_bench PRIVATE tensorcal_locate benchmark::benchmark)
