include(GoogleTest)

add_executable(fleetmpc_core_tests
  test_derivatives.cpp
  test_solver.cpp
  reference_newton.cpp)
target_link_libraries(fleetmpc_core_tests PRIVATE fleetmpc_core GTest::gtest_main)
gtest_discover_tests(fleetmpc_core_tests)

# Allocation counting replaces the global operator new: its own executable.
add_executable(fleetmpc_alloc_tests test_allocations.cpp)
target_link_libraries(fleetmpc_alloc_tests PRIVATE fleetmpc_fleet GTest::gtest_main)
gtest_discover_tests(fleetmpc_alloc_tests)

add_executable(fleetmpc_scenario_tests test_scenarios.cpp test_config.cpp)
target_link_libraries(fleetmpc_scenario_tests PRIVATE fleetmpc_fleet GTest::gtest_main)
target_compile_definitions(fleetmpc_scenario_tests PRIVATE
  FLEETMPC_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config"
  FLEETMPC_CLI="$<TARGET_FILE:fleetmpc>")
add_dependencies(fleetmpc_scenario_tests fleetmpc)
gtest_discover_tests(fleetmpc_scenario_tests PROPERTIES TIMEOUT 600)

add_executable(fleetmpc_fleet_tests test_fleet.cpp)
target_link_libraries(fleetmpc_fleet_tests PRIVATE fleetmpc_fleet GTest::gtest_main)
target_compile_definitions(fleetmpc_fleet_tests PRIVATE FLEETMPC_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
gtest_discover_tests(fleetmpc_fleet_tests PROPERTIES TIMEOUT 600)
