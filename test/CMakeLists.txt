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

add_executable(fleetmpc_mapping_tests test_mapping.cpp)
target_link_libraries(fleetmpc_mapping_tests PRIVATE fleetmpc_mapping GTest::gtest_main)
target_compile_definitions(fleetmpc_mapping_tests PRIVATE
  FLEETMPC_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  FLEETMPC_MAP_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config/maps"
  FLEETMPC_CLI="$<TARGET_FILE:fleetmpc>")
add_dependencies(fleetmpc_mapping_tests fleetmpc)
gtest_discover_tests(fleetmpc_mapping_tests)

# DDS service layer: unit tests, and end-to-end tests with real processes on loopback (label e2e;
# each test has its own DDS domain, so they run in parallel).
add_executable(fleetmpc_service_tests test_service.cpp)
target_link_libraries(fleetmpc_service_tests PRIVATE fleetmpc_service GTest::gtest_main)
target_include_directories(fleetmpc_service_tests PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(fleetmpc_service_tests PRIVATE FLEETMPC_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
gtest_discover_tests(fleetmpc_service_tests)

add_executable(fleetmpc_service_e2e_tests test_service_e2e.cpp)
target_link_libraries(fleetmpc_service_e2e_tests PRIVATE fleetmpc_service GTest::gtest_main)
target_include_directories(fleetmpc_service_e2e_tests PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(fleetmpc_service_e2e_tests PRIVATE
  FLEETMPC_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config"
  FLEETMPC_CLI="$<TARGET_FILE:fleetmpc>")
add_dependencies(fleetmpc_service_e2e_tests fleetmpc)
gtest_discover_tests(fleetmpc_service_e2e_tests PROPERTIES LABELS e2e TIMEOUT 180
  ENVIRONMENT "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/config/cyclonedds-loopback.xml")

add_executable(fleetmpc_map_scenario_tests test_map_scenarios.cpp)
target_link_libraries(fleetmpc_map_scenario_tests PRIVATE fleetmpc_map_scenarios GTest::gtest_main)
target_compile_definitions(fleetmpc_map_scenario_tests PRIVATE
  FLEETMPC_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config"
  FLEETMPC_CLI="$<TARGET_FILE:fleetmpc>")
add_dependencies(fleetmpc_map_scenario_tests fleetmpc)
gtest_discover_tests(fleetmpc_map_scenario_tests PROPERTIES TIMEOUT 600)

# The manager's steady-state loop allocates nothing (malloc interposed: its own executable; it
# starts `fleetmpc sim` and `fleetmpc mission` processes on its own domain, so label e2e).
add_executable(fleetmpc_service_alloc_tests test_service_alloc.cpp)
target_link_libraries(fleetmpc_service_alloc_tests PRIVATE fleetmpc_service GTest::gtest_main)
target_include_directories(fleetmpc_service_alloc_tests PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(fleetmpc_service_alloc_tests PRIVATE
  FLEETMPC_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config"
  FLEETMPC_CLI="$<TARGET_FILE:fleetmpc>")
add_dependencies(fleetmpc_service_alloc_tests fleetmpc)
gtest_discover_tests(fleetmpc_service_alloc_tests PROPERTIES LABELS e2e TIMEOUT 120
  ENVIRONMENT "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/config/cyclonedds-loopback.xml")
