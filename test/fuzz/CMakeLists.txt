# libFuzzer targets (FLEETMPC_FUZZ=ON, clang only; tools/fuzz.sh builds build-fuzz/ and runs
# them). The libraries are built with -fsanitize=fuzzer-no-link,address,undefined (top-level
# CMakeLists.txt); each target links libFuzzer's main.
function(fleetmpc_fuzz_target name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

fleetmpc_fuzz_target(fuzz_scenario fleetmpc_fleet)
fleetmpc_fuzz_target(fuzz_fleet_config fleetmpc_service)
fleetmpc_fuzz_target(fuzz_map fleetmpc_mapping)
fleetmpc_fuzz_target(fuzz_map_spec fleetmpc_mapping)
fleetmpc_fuzz_target(fuzz_sample_validation fleetmpc_service)
add_custom_target(fleetmpc_fuzz_targets DEPENDS fuzz_scenario fuzz_fleet_config fuzz_map
  fuzz_map_spec fuzz_sample_validation)
