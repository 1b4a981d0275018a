# mapping: OctoMap loading, the Euclidean distance field and the map obstacle cost. Depends on core
# and OctoMap / DynamicEDT3D only (never on fleet or src). yaml-cpp reads synthetic map specs.
add_library(fleetmpc_mapping
  src/occupancy_map.cpp
  src/distance_field.cpp
  src/map_avoidance_cost.cpp
  src/map_spec.cpp
  src/path_planner.cpp)
target_include_directories(fleetmpc_mapping PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(fleetmpc_mapping PUBLIC fleetmpc_core octomap octomath PRIVATE dynamicedt3d
  yaml-cpp $<BUILD_INTERFACE:fleetmpc_core_internal>)
set_target_properties(fleetmpc_mapping PROPERTIES EXPORT_NAME mapping)
add_library(fleetmpc::mapping ALIAS fleetmpc_mapping)
