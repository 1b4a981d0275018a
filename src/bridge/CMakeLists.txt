# Drone bridges and motion capture in (docs/driver-guide.md). fleetmpc_bridge_protocol: the pure
# encoders, parsers, the bridge's tick logic and the mocap filter (core types only: no sockets, no
# DDS; unit-tested byte by byte). fleetmpc_bridge: the processes (UDP + DDS) the CLI runs.
add_library(fleetmpc_bridge_protocol STATIC
  at_protocol.cpp
  navdata.cpp
  tello.cpp
  bridge_logic.cpp
  mocap_filter.cpp)
target_include_directories(fleetmpc_bridge_protocol PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(fleetmpc_bridge_protocol PUBLIC fleetmpc_core)

if(FLEETMPC_WITH_DDS)
  add_library(fleetmpc_bridge STATIC udp.cpp bridge_process.cpp mocap_process.cpp bridge_commands.cpp)
  target_include_directories(fleetmpc_bridge PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_link_libraries(fleetmpc_bridge PUBLIC fleetmpc_bridge_protocol fleetmpc_service CLI11::CLI11)
endif()
