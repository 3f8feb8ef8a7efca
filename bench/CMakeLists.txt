# bench/: Google Benchmark programs; figures go to docs/performance.md.
add_executable(calibration_bench calibration_bench.cc)
target_link_libraries(calibration_bench PRIVATE tensorcal_sim benchmark::benchmark)
add_executable(drivers_bench drivers_bench.cc)
target_link_libraries(drivers_bench PRIVATE tensorcal_capture benchmark::benchmark)
add_executable(daemon_bench daemon_bench.cc)
target_link_libraries(daemon_bench PRIVATE tensorcal_daemon benchmark::benchmark)
add_executable(mqtt_bench mqtt_bench.cc)
target_link_libraries(mqtt_bench PRIVATE tensorcal_mqtt tensorcal_daemon benchmark::benchmark)
