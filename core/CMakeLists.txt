# core: model interface, velocity-drone model, cost terms, CMSCGMRES solver. Eigen only.
add_library(fleetmpc_core
  src/dynamics.cpp
  src/velocity_drone_model.cpp
  src/cost_terms.cpp
  src/ocp.cpp
  src/cmscgmres.cpp
  src/saturated_input_model.cpp
  src/batch_math.cpp)
target_include_directories(fleetmpc_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fleetmpc_core PUBLIC Eigen3::Eigen)
# glibc's vector math library (libc6-dev): the batched exponentials of the pair terms in AVX2
# builds (batch_math.cpp); without it they use std::exp.
find_library(FLEETMPC_LIBMVEC mvec)
if(FLEETMPC_LIBMVEC)
  target_compile_definitions(fleetmpc_core PRIVATE FLEETMPC_HAVE_LIBMVEC=1)
  target_link_libraries(fleetmpc_core PRIVATE ${FLEETMPC_LIBMVEC})
endif()
