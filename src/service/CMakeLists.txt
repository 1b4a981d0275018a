# DDS service layer: topic types (idlc), QoS, the fleet manager, the simulator and the clients.
idlc_generate(TARGET fleetmpc_service_idl FILES
  ${CMAKE_CURRENT_SOURCE_DIR}/idl/FleetTypes.idl
  ${CMAKE_CURRENT_SOURCE_DIR}/idl/Ros2Geometry.idl)
# idlc_generate gives an INTERFACE library whose .c would be compiled into every consumer: wrap the
# generated C once. It is C99, not C++.
add_library(fleetmpc_service_types STATIC)
target_link_libraries(fleetmpc_service_types PRIVATE fleetmpc_service_idl PUBLIC CycloneDDS::ddsc)
target_include_directories(fleetmpc_service_types PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(fleetmpc_service_types PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_library(fleetmpc_service STATIC
  dds_support.cpp
  service_config.cpp
  sample_validation.cpp
  log_limiter.cpp
  dynamic_fleet.cpp
  journal.cpp
  fleet_manager.cpp
  drone_simulator.cpp
  clients.cpp
  service_commands.cpp)
target_include_directories(fleetmpc_service PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(fleetmpc_service PUBLIC fleetmpc_fleet fleetmpc_map_scenarios fleetmpc_service_types CycloneDDS::ddsc
  yaml-cpp CLI11::CLI11 PRIVATE nlohmann_json::nlohmann_json)
