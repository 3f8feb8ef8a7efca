# sim/: the rig's physics for simulation (scenarios, attitude plans, noise, faults).
add_library(tensorcal_sim STATIC scenario.cc)
target_link_libraries(tensorcal_sim PUBLIC tensorcal_calib)
