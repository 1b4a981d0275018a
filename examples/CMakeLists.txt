# Examples of fleetmpc used as an installed package: configure against an install prefix,
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=<prefix>
# with the compiler's default flags (no -march: the public types' layout does not depend on it).
cmake_minimum_required(VERSION 3.16)
project(fleetmpc_examples LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(fleetmpc CONFIG REQUIRED)
message(STATUS "fleetmpc ${fleetmpc_VERSION} (${fleetmpc_INSTALLED_COMPONENTS}), libraries built "
               "for -march=${fleetmpc_BUILD_MARCH}")

# The paper's OCP from core types, in closed loop on the simulated drone (fleet's plant).
add_executable(paper_square paper_square.cpp)
target_link_libraries(paper_square PRIVATE fleetmpc::fleet)

# A 4-drone scenario built in code (no YAML) and run with runScenario.
add_executable(fleet_from_code fleet_from_code.cpp)
target_link_libraries(fleet_from_code PRIVATE fleetmpc::fleet)

# ABI check (tools/test_examples.sh): a scenario file run through the public API by a program
# compiled with the compiler's defaults, and the same program with the libraries' -march.
add_executable(abi_check abi_check.cpp)
target_link_libraries(abi_check PRIVATE fleetmpc::fleet)
if(NOT fleetmpc_BUILD_MARCH STREQUAL "default")
  add_executable(abi_check_march abi_check.cpp)
  target_link_libraries(abi_check_march PRIVATE fleetmpc::fleet)
  target_compile_options(abi_check_march PRIVATE -march=${fleetmpc_BUILD_MARCH})
endif()

# A minimal drone driver on the DDS service's topics (installed with FLEETMPC_WITH_DDS).
if(TARGET fleetmpc::service)
  add_executable(minimal_driver minimal_driver.cpp)
  target_link_libraries(minimal_driver PRIVATE fleetmpc::service)
endif()
