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
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
# Nothing here reads errno after a math call: without the errno side effect sqrt is one
# instruction and vectorises (the input bounds' kernel). IEEE semantics are unchanged.
add_compile_options(-fno-math-errno)

# Instruction set. It never changes the layout of a public type: fleetmpc::core carries
# EIGEN_MAX_STATIC_ALIGN_BYTES=16 and EIGEN_MALLOC_ALREADY_ALIGNED=0 to every consumer
# (core/CMakeLists.txt), so an application built with other flags links safely. The controller is built on the machine that runs it (tools/setup.sh, CI), so
# "auto" targets x86-64-v3 (AVX2, FMA: the per-stage kernels contract to FMA, the GMRES vectors
# are 4 wide) when the build host runs it, and the compiler's default otherwise. Not
# -march=native: AVX-512 code would not run under valgrind, whose instruction counts the README
# quotes. Set FLEETMPC_ARCH to a -march value to choose, or to "default" for the compiler's.
set(FLEETMPC_ARCH "auto" CACHE STRING "-march for all targets: auto, default, or a -march value")
set(fleetmpc_march "")
if(FLEETMPC_ARCH STREQUAL "auto")
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag("-march=x86-64-v3" FLEETMPC_COMPILER_HAS_X86_64_V3)
  if(FLEETMPC_COMPILER_HAS_X86_64_V3)
    try_run(fleetmpc_v3_run fleetmpc_v3_compiled ${CMAKE_CURRENT_BINARY_DIR}/host_arch
            ${PROJECT_SOURCE_DIR}/cmake/host_arch.cpp)
    if(fleetmpc_v3_compiled AND fleetmpc_v3_run EQUAL 0)
      set(fleetmpc_march "x86-64-v3")
    endif()
  endif()
elseif(NOT FLEETMPC_ARCH STREQUAL "default")
  include(CheckCXXCompilerFlag)
  string(MAKE_C_IDENTIFIER "FLEETMPC_COMPILER_TAKES_${FLEETMPC_ARCH}" fleetmpc_arch_check)
  check_cxx_compiler_flag("-march=${FLEETMPC_ARCH}" ${fleetmpc_arch_check})
  if(NOT ${fleetmpc_arch_check})
    message(FATAL_ERROR "FLEETMPC_ARCH=${FLEETMPC_ARCH}: the compiler refuses -march=${FLEETMPC_ARCH} "
                        "(use auto, default, or a -march value such as x86-64-v3)")
  endif()
  set(fleetmpc_march "${FLEETMPC_ARCH}")
endif()
set(FLEETMPC_MARCH_STRING "default")
if(fleetmpc_march)
  set(FLEETMPC_MARCH_STRING "${fleetmpc_march}")
  add_compile_options(-march=${fleetmpc_march})
  message(STATUS "fleetmpc: -march=${fleetmpc_march} (FLEETMPC_ARCH=${FLEETMPC_ARCH})")
else()
  message(STATUS "fleetmpc: the compiler's default instruction set (FLEETMPC_ARCH=${FLEETMPC_ARCH})")
endif()

# Layers. core needs Eigen only; each option below adds a layer and its dependencies, and a
# missing dependency of an enabled layer is a configure error naming the Debian package.
option(FLEETMPC_WITH_FLEET "fleet/: scenarios, fleet controller, runner (yaml-cpp, nlohmann_json)" ON)
option(FLEETMPC_WITH_MAPPING "mapping/: OctoMap maps (liboctomap-dev, libdynamicedt3d-dev)" ON)
option(FLEETMPC_WITH_DDS "src/service: the Cyclone DDS service (cyclonedds-dev); needs fleet and mapping" ON)
# Tests and benchmarks: on by default in a build of fleetmpc itself, off in a project that adds it
# with add_subdirectory.
set(fleetmpc_top_level OFF)
if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  set(fleetmpc_top_level ON)
endif()
option(FLEETMPC_BUILD_TESTS "Build the GoogleTest suite" ${fleetmpc_top_level})
option(FLEETMPC_BUILD_BENCHMARKS "Build the Google Benchmark executables" ${fleetmpc_top_level})
option(FLEETMPC_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
if(FLEETMPC_WITH_DDS AND NOT (FLEETMPC_WITH_FLEET AND FLEETMPC_WITH_MAPPING))
  message(FATAL_ERROR "fleetmpc: FLEETMPC_WITH_DDS needs FLEETMPC_WITH_FLEET and FLEETMPC_WITH_MAPPING "
                      "(the service loads scenario maps); set -DFLEETMPC_WITH_DDS=OFF")
endif()
if(FLEETMPC_WITH_MAPPING AND NOT FLEETMPC_WITH_FLEET)
  message(STATUS "fleetmpc: FLEETMPC_WITH_FLEET=OFF: the mapping library alone, no CLI")
endif()
# The fleetmpc CLI: run, bench and map commands; the service commands when FLEETMPC_WITH_DDS.
if(FLEETMPC_WITH_FLEET AND FLEETMPC_WITH_MAPPING)
  set(FLEETMPC_BUILD_CLI ON)
else()
  set(FLEETMPC_BUILD_CLI OFF)
  message(STATUS "fleetmpc: the fleetmpc CLI needs FLEETMPC_WITH_FLEET and FLEETMPC_WITH_MAPPING: skipped")
endif()

option(FLEETMPC_FUZZ "Build the libFuzzer targets of test/fuzz (clang only; tools/fuzz.sh)" OFF)

add_compile_options(-Wall -Wextra -Wpedantic)
if(FLEETMPC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
# Fuzzing: every library instrumented for libFuzzer's coverage and for ASan + UBSan (an undefined
# behaviour stops the run like a crash); the targets link libFuzzer's main (test/fuzz).
if(FLEETMPC_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "FLEETMPC_FUZZ needs clang (libFuzzer): configure with "
                        "-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ (tools/fuzz.sh does)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

# fleetmpc_require(PACKAGE "DEBIAN PACKAGES" OPTION [find_package arguments...])
macro(fleetmpc_require pkg debian option)
  find_package(${pkg} ${ARGN} QUIET)
  if(NOT ${pkg}_FOUND)
    message(FATAL_ERROR "fleetmpc: ${option} needs ${pkg}, not found: install the Debian package "
                        "${debian} (apt-get install ${debian}, or tools/setup.sh), or configure "
                        "with -D${option}=OFF")
  endif()
endmacro()

fleetmpc_require(Eigen3 libeigen3-dev "the core" 3.3 NO_MODULE)
if(FLEETMPC_WITH_FLEET OR FLEETMPC_WITH_MAPPING)
  fleetmpc_require(yaml-cpp libyaml-cpp-dev FLEETMPC_WITH_FLEET)
endif()
if(FLEETMPC_WITH_FLEET)
  fleetmpc_require(nlohmann_json nlohmann-json3-dev FLEETMPC_WITH_FLEET 3)
endif()
if(FLEETMPC_BUILD_CLI)
  fleetmpc_require(CLI11 libcli11-dev FLEETMPC_WITH_FLEET)
endif()
if(FLEETMPC_WITH_MAPPING)
  fleetmpc_require(octomap liboctomap-dev FLEETMPC_WITH_MAPPING)
  fleetmpc_require(dynamicEDT3D libdynamicedt3d-dev FLEETMPC_WITH_MAPPING)
endif()
if(FLEETMPC_WITH_DDS)
  # DDS service layer (src/service); also brings idlc_generate (cyclonedds-tools: idlc).
  fleetmpc_require(CycloneDDS "cyclonedds-dev cyclonedds-tools" FLEETMPC_WITH_DDS)
endif()

include(GNUInstallDirs)
# Generated public header: the project version and the instruction set of this build.
configure_file(${PROJECT_SOURCE_DIR}/cmake/version.hpp.in ${PROJECT_BINARY_DIR}/include/fleetmpc/version.hpp @ONLY)

add_subdirectory(core)
if(FLEETMPC_WITH_FLEET)
  add_subdirectory(fleet)
endif()
if(FLEETMPC_WITH_MAPPING)
  add_subdirectory(mapping)
endif()
if(FLEETMPC_BUILD_CLI OR FLEETMPC_WITH_DDS)
  add_subdirectory(src)
endif()

if(FLEETMPC_BUILD_TESTS)
  enable_testing()
  fleetmpc_require(GTest libgtest-dev FLEETMPC_BUILD_TESTS)
  add_subdirectory(test)
endif()
if(FLEETMPC_FUZZ)
  add_subdirectory(test/fuzz)
endif()
if(FLEETMPC_BUILD_BENCHMARKS AND FLEETMPC_BUILD_CLI)
  fleetmpc_require(benchmark libbenchmark-dev FLEETMPC_BUILD_BENCHMARKS)
  add_subdirectory(tools/benchmarks)
endif()

include(${PROJECT_SOURCE_DIR}/cmake/install.cmake)
