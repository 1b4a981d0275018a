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

# Instruction set. The controller is built on the machine that runs it (tools/setup.sh, CI), so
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
    try_run(fleetmpc_v3_run fleetmpc_v3_compiled ${CMAKE_BINARY_DIR}/host_arch
            ${CMAKE_SOURCE_DIR}/cmake/host_arch.cpp)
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
if(fleetmpc_march)
  add_compile_options(-march=${fleetmpc_march})
  message(STATUS "fleetmpc: -march=${fleetmpc_march} (FLEETMPC_ARCH=${FLEETMPC_ARCH})")
else()
  message(STATUS "fleetmpc: the compiler's default instruction set (FLEETMPC_ARCH=${FLEETMPC_ARCH})")
endif()

option(FLEETMPC_BUILD_TESTS "Build the GoogleTest suite" ON)
option(FLEETMPC_BUILD_BENCHMARKS "Build the Google Benchmark executables" ON)
option(FLEETMPC_SANITIZE "Build with AddressSanitizer and UBSan" OFF)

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
if(FLEETMPC_FUZZ)
  add_subdirectory(test/fuzz)
endif()
if(FLEETMPC_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(tools/benchmarks)
endif()
