# core: model interface, velocity-drone model, cost terms, CMSCGMRES solver. Eigen only.
add_library(fleetmpc_core
  src/dynamics.cpp
  src/drone_model.cpp
  src/velocity_drone_model.cpp
  src/velocity_lag_drone_model.cpp
  src/cost_terms.cpp
  src/ocp.cpp
  src/cmscgmres.cpp
  src/saturated_input_model.cpp
  src/batch_math.cpp
  src/thread_pool.cpp)
target_include_directories(fleetmpc_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# The solver's thread pool (SolverSettings::threads).
find_package(Threads REQUIRED)
target_link_libraries(fleetmpc_core PUBLIC Eigen3::Eigen Threads::Threads)
# One layout of the public types whatever -march the library and an application use: with AVX,
# Eigen would align fixed-size vectorizable members (Vec4, Vec6, 6x6 matrices) to 32 bytes instead
# of SSE2's 16 and pick its handmade aligned malloc instead of glibc's, so a DroneSpec built by the
# library would not be the application's, nor could one side free the other's heap matrices.
# Public: every consumer compiles with the same two (fleetmpc/core/abi.hpp checks). Eigen still
# vectorizes 4-wide, with unaligned loads on fixed-size objects.
target_compile_definitions(fleetmpc_core PUBLIC EIGEN_MAX_STATIC_ALIGN_BYTES=16
  EIGEN_MALLOC_ALREADY_ALIGNED=0)
set_target_properties(fleetmpc_core PROPERTIES EXPORT_NAME core)
add_library(fleetmpc::core ALIAS fleetmpc_core)
# Private headers shared by core, fleet, mapping, the service and the CLI (intrinsics:
# batch_math.hpp; yaml_duplicates.hpp, which needs yaml-cpp, a dependency core does not have); never
# installed. Link it as $<BUILD_INTERFACE:fleetmpc_core_internal>.
add_library(fleetmpc_core_internal INTERFACE)
target_include_directories(fleetmpc_core_internal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/src/include)
target_link_libraries(fleetmpc_core PRIVATE $<BUILD_INTERFACE:fleetmpc_core_internal>)
# glibc's vector math library (libc6-dev): the batched exponentials of the pair terms in AVX2
# builds (batch_math.cpp); without it they use std::exp.
find_library(FLEETMPC_LIBMVEC mvec)
if(FLEETMPC_LIBMVEC)
  target_compile_definitions(fleetmpc_core PRIVATE FLEETMPC_HAVE_LIBMVEC=1)
  target_link_libraries(fleetmpc_core PRIVATE ${FLEETMPC_LIBMVEC})
endif()
