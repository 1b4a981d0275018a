cmake_minimum_required(VERSION 3.16)
# C is enabled for idlc's generated sources (service layer, src/).
project(fleetmpc VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Release: -O3 without -march=native so binaries and callgrind counts are portable between machines.
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

option(FLEETMPC_BUILD_TESTS "Build the GoogleTest suite" ON)
option(FLEETMPC_BUILD_BENCHMARKS "Build the Google Benchmark executables" ON)
option(FLEETMPC_SANITIZE "Build with AddressSanitizer and UBSan" OFF)

add_compile_options(-Wall -Wextra -Wpedantic)
if(FLEETMPC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(octomap REQUIRED)
find_package(dynamicEDT3D REQUIRED)
# DDS service layer (src/service); also brings idlc_generate.
find_package(CycloneDDS REQUIRED)

add_subdirectory(core)
add_subdirectory(fleet)
add_subdirectory(mapping)
add_subdirectory(src)

if(FLEETMPC_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(test)
endif()
if(FLEETMPC_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(tools/benchmarks)
endif()
