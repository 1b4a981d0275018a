#pragma once
/// The Eigen configuration that fixes the layout of fleetmpc's public types. The libraries and
/// every application must agree on it whatever -march each is compiled with: fleetmpc::core sets
/// both macros as public compile definitions (CMake consumers get them from the target). Without
/// them an AVX build aligns fixed-size vectorizable members (Vec4, Vec6, 6x6 matrices) to 32 bytes
/// and an SSE2 build to 16, and only one of them uses Eigen's handmade aligned malloc: a struct
/// or a heap matrix passed between the two would be misread or freed wrongly.
#include <Eigen/Core>

#if !defined(EIGEN_MAX_STATIC_ALIGN_BYTES) || EIGEN_MAX_STATIC_ALIGN_BYTES != 16
#error "fleetmpc: compile with -DEIGEN_MAX_STATIC_ALIGN_BYTES=16 (link fleetmpc::core with CMake)"
#endif
#if !defined(EIGEN_MALLOC_ALREADY_ALIGNED) || EIGEN_MALLOC_ALREADY_ALIGNED != 0
#error "fleetmpc: compile with -DEIGEN_MALLOC_ALREADY_ALIGNED=0 (link fleetmpc::core with CMake)"
#endif
