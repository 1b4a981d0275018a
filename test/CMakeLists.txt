include(GoogleTest)

# fleetmpc_test(NAME SOURCES ... LIBS ... [CLI] [DDS] [LABELS ...] [TIMEOUT s] [SERIAL filter])
# One GoogleTest executable: config and test-data paths compiled in; CLI: the fleetmpc executable's
# path as FLEETMPC_CLI (built first); DDS: the service's private headers and the loopback Cyclone
# configuration for every test. SERIAL: the tests matching this GoogleTest filter run alone
# (RUN_SERIAL): real-time tests whose deadlines a test beside them on two cores would break.
# MATCH_LABELS "REGEX=LABEL" ...: the tests whose name matches REGEX get LABELS and LABEL (ctest's
# scripts cannot read a property back, so one match per test).
function(fleetmpc_test name)
  cmake_parse_arguments(T "CLI;DDS" "TIMEOUT;SERIAL" "SOURCES;LIBS;LABELS;MATCH_LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    FLEETMPC_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config"
    FLEETMPC_MAP_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config/maps"
    FLEETMPC_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
  set(props)
  if(T_CLI)
    target_compile_definitions(${name} PRIVATE FLEETMPC_CLI="$<TARGET_FILE:fleetmpc>")
    add_dependencies(${name} fleetmpc)
  endif()
  if(T_DDS)
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
    list(APPEND props ENVIRONMENT
      "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/config/cyclonedds-loopback.xml")
  endif()
  # gtest_discover_tests flattens list values: several labels are set by a script ctest runs
  # after the discovered tests (TEST_INCLUDE_FILES), one label directly.
  list(LENGTH T_LABELS n_labels)
  if(n_labels EQUAL 1)
    list(APPEND props LABELS ${T_LABELS})
  endif()
  if(T_TIMEOUT)
    list(APPEND props TIMEOUT ${T_TIMEOUT})
  endif()
  if(T_SERIAL)
    gtest_discover_tests(${name} TEST_FILTER "-${T_SERIAL}" PROPERTIES ${props}
      TEST_LIST ${name}_parallel)
    gtest_discover_tests(${name} TEST_FILTER "${T_SERIAL}" PROPERTIES ${props} RUN_SERIAL TRUE
      TEST_LIST ${name}_serial)
  else()
    gtest_discover_tests(${name} PROPERTIES ${props} TEST_LIST ${name}_parallel)
  endif()
  if(n_labels GREATER 1)
    set(script "${CMAKE_CURRENT_BINARY_DIR}/${name}_labels.cmake")
    file(WRITE "${script}"
      "foreach(t IN LISTS ${name}_parallel ${name}_serial)\n"
      "  set_tests_properties(\"\${t}\" PROPERTIES LABELS \"${T_LABELS}\")\n"
      "endforeach()\n")
    set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${script}")
  endif()
  if(T_MATCH_LABELS)
    set(script "${CMAKE_CURRENT_BINARY_DIR}/${name}_match_labels.cmake")
    set(body "")
    foreach(pair IN LISTS T_MATCH_LABELS)
      string(REPLACE "=" ";" kv "${pair}")
      list(GET kv 0 regex)
      list(GET kv 1 label)
      string(APPEND body
        "foreach(t IN LISTS ${name}_parallel ${name}_serial)\n"
        "  if(t MATCHES \"${regex}\")\n"
        "    set_tests_properties(\"\${t}\" PROPERTIES LABELS \"${T_LABELS};${label}\")\n"
        "  endif()\n"
        "endforeach()\n")
    endforeach()
    file(WRITE "${script}" "${body}")
    set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${script}")
  endif()
endfunction()

# Each executable is built when the layers it needs are: core alone (FLEETMPC_WITH_FLEET=OFF,
# FLEETMPC_WITH_MAPPING=OFF, FLEETMPC_WITH_DDS=OFF) builds and runs the core tests only; the tests
# that start the fleetmpc CLI need it (fleet and mapping), the service tests need DDS.
fleetmpc_test(fleetmpc_core_tests
  SOURCES test_derivatives.cpp test_solver.cpp test_drone_models.cpp reference_newton.cpp
  LIBS fleetmpc_core $<BUILD_INTERFACE:fleetmpc_core_internal>)
if(FLEETMPC_WITH_FLEET)
  # Allocation counting interposes malloc (allocation_counter.hpp): own executables.
  fleetmpc_test(fleetmpc_alloc_tests SOURCES test_allocations.cpp LIBS fleetmpc_fleet)
  fleetmpc_test(fleetmpc_fleet_tests SOURCES test_fleet.cpp test_braking.cpp LIBS fleetmpc_fleet TIMEOUT 600)
  # Converged mode against the exact NMPC in closed loop (dense reference Newton every update).
  fleetmpc_test(fleetmpc_converged_tests
    SOURCES test_converged.cpp reference_newton.cpp LIBS fleetmpc_fleet TIMEOUT 900)
  # docs/reference.md documents every key the configuration loaders allow (reads their sources).
  fleetmpc_test(fleetmpc_reference_tests SOURCES test_reference.cpp LIBS fleetmpc_fleet)
  target_compile_definitions(fleetmpc_reference_tests PRIVATE
    FLEETMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
if(FLEETMPC_BUILD_CLI)
  fleetmpc_test(fleetmpc_scenario_tests
    SOURCES test_scenarios.cpp test_config.cpp LIBS fleetmpc_fleet CLI TIMEOUT 600)
  fleetmpc_test(fleetmpc_mapping_tests SOURCES test_mapping.cpp test_path_planner.cpp
    LIBS fleetmpc_mapping $<BUILD_INTERFACE:fleetmpc_core_internal> CLI)
  fleetmpc_test(fleetmpc_map_scenario_tests
    SOURCES test_map_scenarios.cpp
    LIBS fleetmpc_map_scenarios $<BUILD_INTERFACE:fleetmpc_core_internal> CLI TIMEOUT 600)
  # The command line as a user meets it: exit codes, --out and --force, plots, the per-drone
  # table, the spacing warning; every shipped configuration with its map.
  fleetmpc_test(fleetmpc_cli_tests
    SOURCES test_cli.cpp LIBS fleetmpc_map_scenarios nlohmann_json::nlohmann_json CLI TIMEOUT 300)
  target_include_directories(fleetmpc_cli_tests PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_compile_definitions(fleetmpc_cli_tests PRIVATE FLEETMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
if(FLEETMPC_WITH_DDS)
  # DDS service layer: unit tests, and end-to-end tests with real processes on loopback (label e2e;
  # each test has its own DDS domain, so they run in parallel; the real-time flights, which count
  # deadline misses and check separations on the wall clock, run alone). The allocation test starts
  # `fleetmpc sim` and `fleetmpc mission` processes on its own domain: e2e too.
  fleetmpc_test(fleetmpc_service_tests SOURCES test_service.cpp LIBS fleetmpc_service DDS)
  fleetmpc_test(fleetmpc_service_e2e_tests
    SOURCES test_service_e2e.cpp LIBS fleetmpc_service CLI DDS LABELS e2e TIMEOUT 180
    SERIAL "ServiceE2E.Realtime*"
    # Ownership without DDS Security (the security issue's unsecured attacks); the faults of the
    # safety issue that live here (restart, unconfirmed targets, arena, frozen drone, 50 drones).
    MATCH_LABELS "SecondStateWriter|ReplayedOldState|RogueCommands=security"
      "RestartKeepsConfirmedTarget|TargetWithoutManager|TargetsOutsideTheArena|StatesOutsideTheArena|FrozenDrone|FiftyDrones=faults")
  # Maps over DDS (issue 18): target checks, a detour, the plan check; domains 190-197.
  fleetmpc_test(fleetmpc_map_service_tests
    SOURCES test_map_service.cpp LIBS fleetmpc_service $<BUILD_INTERFACE:fleetmpc_core_internal>
    CLI DDS LABELS e2e TIMEOUT 180)
  fleetmpc_test(fleetmpc_service_alloc_tests
    SOURCES test_service_alloc.cpp LIBS fleetmpc_service CLI DDS LABELS e2e TIMEOUT 120)
  # Fault suite (test_faults.cpp): real-time flights with one process per drone and one fault
  # each, checked on the simulators' true positions. Every flight runs alone (SERIAL): two on two
  # cores would measure the machine, not the fault. CI runs a subset (the file's header; ~6 min).
  fleetmpc_test(fleetmpc_fault_tests
    SOURCES test_faults.cpp LIBS fleetmpc_service CLI DDS LABELS faults e2e TIMEOUT 120
    SERIAL "*")
  # DDS Security (label security): certificates from tools/make-certs.sh (openssl) in the
  # fixture; secured `fleetmpc` processes on loopback, domains 160-179. The secured real-time
  # swap runs alone.
  fleetmpc_test(fleetmpc_security_tests
    SOURCES test_security.cpp LIBS fleetmpc_service CLI DDS LABELS security TIMEOUT 180
    SERIAL "SecurityE2E.Realtime*")
endif()
if(FLEETMPC_WITH_FLEET AND TARGET fleetmpc_bridge_protocol)
  # Drone bridges: protocol encoders/parsers, the bridge's tick logic, the mocap filter (no DDS).
  fleetmpc_test(fleetmpc_bridge_tests SOURCES test_bridge.cpp
    LIBS fleetmpc_bridge_protocol fleetmpc_fleet LABELS bridge)
endif()
if(FLEETMPC_WITH_DDS)
  # Bridges end to end: serve + mocap + bridge + a fake AR.Drone on loopback, domains 180-189,
  # 198, 199, 201.
  # The closed-loop flight compares real time with `run`: alone (SERIAL).
  fleetmpc_test(fleetmpc_bridge_e2e_tests SOURCES test_bridge_e2e.cpp
    LIBS fleetmpc_bridge fleetmpc_service CLI DDS LABELS bridge TIMEOUT 120 SERIAL "BridgeE2E.*")
endif()
