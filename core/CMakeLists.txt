# core: model interface, velocity-drone model, cost terms, CMSCGMRES solver. Eigen only.
add_library(fleetmpc_core
  src/dynamics.cpp
  src/velocity_drone_model.cpp
  src/cost_terms.cpp
  src/ocp.cpp
  src/cmscgmres.cpp
  src/saturated_input_model.cpp)
target_include_directories(fleetmpc_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fleetmpc_core PUBLIC Eigen3::Eigen)
