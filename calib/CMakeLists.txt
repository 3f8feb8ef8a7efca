# calib/: the maths of docs/spec.md and docs/method.md. Values in, values out: no I/O, no logging.
add_library(tensorcal_calib STATIC
  calibrate.cc ceres_util.cc dense_lm.cc joint.cc joint_solver.cc linalg.cc method_fit.cc
  method_table.cc metrics.cc model.cc outliers.cc quality.cc reference.cc sensor_fit.cc
  temperature.cc temperature_rounds.cc verdict.cc
  methods/artificial.cc methods/first_order.cc methods/joint.cc methods/single_sensor.cc
  methods/two_step.cc methods/vector.cc frame_alignment.cc)
target_include_directories(tensorcal_calib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tensorcal_calib PUBLIC Eigen3::Eigen Ceres::ceres)
