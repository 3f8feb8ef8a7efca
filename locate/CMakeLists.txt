# locate/: finding and locating buried dipoles from a survey's calibrated vectors.
# Pure maths beside calib/: values in, values out, no I/O, no clock, no logging.
add_library(tensorcal_locate STATIC
  background.cc bound.cc detect.cc fit.cc joint.cc live.cc locate.cc model.cc
  pass_background.cc star.cc store.cc)
target_link_libraries(tensorcal_locate PUBLIC tensorcal_calib)
# The fit's model and normal equations are most of `tensorcal targets`: -O3 lets
# GCC vectorise their small fixed-size loops (a quarter less time). It changes no
# result: without -ffast-math GCC neither reorders nor fuses floating-point
# operations at any level.
if(NOT CMAKE_BUILD_TYPE STREQUAL "Debug")
  set_source_files_properties(joint.cc model.cc PROPERTIES COMPILE_OPTIONS -O3)
endif()
