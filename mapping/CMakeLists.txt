# mapping: OctoMap loading, the Euclidean distance field and the map obstacle cost. Depends on core
# and OctoMap / DynamicEDT3D only (never on fleet or src). yaml-cpp reads synthetic map specs.
add_library(fleetmpc_mapping
  src/occupancy_map.cpp
  src/distance_field.cpp
  src/map_avoidance_cost.cpp
  src/map_spec.cpp)
target_include_directories(fleetmpc_mapping PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fleetmpc_mapping PUBLIC fleetmpc_core octomap octomath PRIVATE dynamicedt3d
  yaml-cpp)
