# sim/: the rig's physics for simulation (scenarios, attitude plans, noise, faults,
# and the survey world of buried targets).
add_library(tensorcal_sim STATIC scenario.cc survey_world.cc)
target_link_libraries(tensorcal_sim PUBLIC tensorcal_calib)
