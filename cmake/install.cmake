# cmake --install: libraries, headers, the fleetmpc CLI, the IDL, the configs and the plot script,
# and a CMake package (find_package(fleetmpc CONFIG [COMPONENTS core fleet mapping service])) with
# one export set per layer. Nothing installed refers to the source or the build tree.
include(CMakePackageConfigHelpers)
set(FLEETMPC_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/fleetmpc)

install(TARGETS fleetmpc_core EXPORT fleetmpc-core
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/core/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${PROJECT_BINARY_DIR}/include/fleetmpc/version.hpp
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/fleetmpc)
install(EXPORT fleetmpc-core NAMESPACE fleetmpc:: DESTINATION ${FLEETMPC_INSTALL_CMAKEDIR})
set(FLEETMPC_COMPONENTS core)

if(FLEETMPC_WITH_FLEET)
  install(TARGETS fleetmpc_fleet EXPORT fleetmpc-fleet ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/fleet/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT fleetmpc-fleet NAMESPACE fleetmpc:: DESTINATION ${FLEETMPC_INSTALL_CMAKEDIR})
  list(APPEND FLEETMPC_COMPONENTS fleet)
endif()
if(FLEETMPC_WITH_MAPPING)
  set(fleetmpc_mapping_targets fleetmpc_mapping)
  if(FLEETMPC_WITH_FLEET)
    # The scenario-map glue (src/map_scenario.hpp): fleet runs with a scenario's map: section.
    list(APPEND fleetmpc_mapping_targets fleetmpc_map_scenarios)
    install(FILES ${PROJECT_SOURCE_DIR}/src/map_scenario.hpp
      DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/fleetmpc)
  endif()
  install(TARGETS ${fleetmpc_mapping_targets} EXPORT fleetmpc-mapping
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/mapping/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT fleetmpc-mapping NAMESPACE fleetmpc:: DESTINATION ${FLEETMPC_INSTALL_CMAKEDIR})
  list(APPEND FLEETMPC_COMPONENTS mapping)
endif()
if(FLEETMPC_WITH_DDS)
  install(TARGETS fleetmpc_service fleetmpc_service_types EXPORT fleetmpc-service
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  # The service headers (a driver needs dds_support.hpp: topics, QoS, RAII) and the C types idlc
  # generated from the IDL, side by side in include/fleetmpc/service.
  file(GLOB fleetmpc_service_headers ${PROJECT_SOURCE_DIR}/src/service/*.hpp)
  install(FILES ${fleetmpc_service_headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/fleetmpc/service)
  # idlc's headers name the build and source paths in their comment block: installed with the
  # folders cut from those (nothing installed refers to the trees it was built from).
  foreach(h FleetTypes.h Ros2Geometry.h)
    install(CODE "
      file(READ \"${PROJECT_BINARY_DIR}/src/service/${h}\" text)
      string(REPLACE \"${PROJECT_BINARY_DIR}/src/service/\" \"\" text \"\${text}\")
      string(REPLACE \"${PROJECT_SOURCE_DIR}/src/service/idl/\" \"idl/\" text \"\${text}\")
      set(dst \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_INCLUDEDIR}/fleetmpc/service/${h}\")
      message(STATUS \"Installing: \${dst}\")
      file(WRITE \"\${dst}\" \"\${text}\")")
  endforeach()
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/src/service/idl/ DESTINATION ${CMAKE_INSTALL_DATADIR}/fleetmpc/idl)
  install(EXPORT fleetmpc-service NAMESPACE fleetmpc:: DESTINATION ${FLEETMPC_INSTALL_CMAKEDIR})
  list(APPEND FLEETMPC_COMPONENTS service)
endif()
if(FLEETMPC_BUILD_CLI)
  install(TARGETS fleetmpc RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
install(DIRECTORY ${PROJECT_SOURCE_DIR}/config DESTINATION ${CMAKE_INSTALL_DATADIR}/fleetmpc)
install(PROGRAMS ${PROJECT_SOURCE_DIR}/tools/plot_run.py DESTINATION ${CMAKE_INSTALL_DATADIR}/fleetmpc)

configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/fleetmpcConfig.cmake.in
  ${PROJECT_BINARY_DIR}/fleetmpcConfig.cmake INSTALL_DESTINATION ${FLEETMPC_INSTALL_CMAKEDIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/fleetmpcConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/fleetmpcConfig.cmake ${PROJECT_BINARY_DIR}/fleetmpcConfigVersion.cmake
  DESTINATION ${FLEETMPC_INSTALL_CMAKEDIR})
