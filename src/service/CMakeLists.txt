# DDS service layer: topic types (idlc), QoS, the fleet manager, the simulator and the clients.
idlc_generate(TARGET fleetmpc_service_idl FILES
  ${CMAKE_CURRENT_SOURCE_DIR}/idl/FleetTypes.idl
  ${CMAKE_CURRENT_SOURCE_DIR}/idl/Ros2Geometry.idl)
# idlc_generate gives an INTERFACE library whose .c would be compiled into every consumer: wrap the
# generated C once. It is C99, not C++.
add_library(fleetmpc_service_types STATIC)
target_link_libraries(fleetmpc_service_types PRIVATE $<BUILD_INTERFACE:fleetmpc_service_idl>
  PUBLIC CycloneDDS::ddsc)
target_include_directories(fleetmpc_service_types PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/fleetmpc/service>)
set_target_properties(fleetmpc_service_types PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_library(fleetmpc_service STATIC
  dds_support.cpp
  service_config.cpp
  sample_validation.cpp
  log_limiter.cpp
  dynamic_fleet.cpp
  journal.cpp
  fleet_manager.cpp
  path_worker.cpp
  drone_simulator.cpp
  clients.cpp
  service_commands.cpp)
# Installed as include/fleetmpc/service/ (the generated FleetTypes.h and Ros2Geometry.h beside
# them): consumers write #include <fleetmpc/service/dds_support.hpp>.
target_include_directories(fleetmpc_service PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/fleetmpc/service>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(fleetmpc_service PUBLIC fleetmpc_fleet fleetmpc_map_scenarios fleetmpc_service_types CycloneDDS::ddsc
  yaml-cpp CLI11::CLI11 PRIVATE nlohmann_json::nlohmann_json $<BUILD_INTERFACE:fleetmpc_core_internal>)
set_target_properties(fleetmpc_service PROPERTIES EXPORT_NAME service)
set_target_properties(fleetmpc_service_types PROPERTIES EXPORT_NAME service_types)
add_library(fleetmpc::service ALIAS fleetmpc_service)
