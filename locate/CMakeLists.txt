# locate/: finding and locating buried dipoles from a survey's calibrated vectors.
# Pure maths beside calib/: values in, values out, no I/O, no clock, no logging.
add_library(tensorcal_locate STATIC
  background.cc bound.cc detect.cc fit.cc joint.cc live.cc locate.cc model.cc
  pass_background.cc star.cc store.cc)
target_link_libraries(tensorcal_locate PUBLIC tensorcal_calib)
