# calib/: the maths of docs/spec.md and docs/method.md. Values in, values out: no I/O, no logging.
add_library(tensorcal_calib STATIC
  calibrate.cc ceres_util.cc dense_lm.cc joint.cc joint_solver.cc linalg.cc method_traits.cc
  metrics.cc model.cc reference.cc sensor_fit.cc temperature.cc)
target_include_directories(tensorcal_calib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tensorcal_calib PUBLIC Eigen3::Eigen Ceres::ceres)
