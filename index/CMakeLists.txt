# flatmpc::index — the runtime core: problem data, flatness maps, the condensed
# mpQP, the dense QP solver (online MPC). Eigen and Boost only.
add_library(flatmpc_index
  active_set_law.cpp
  atomic_file.cpp
  controller.cpp
  distinct_laws.cpp
  explicit_mpc.cpp
  explicit_solution.cpp
  feasible_set_rows.cpp
  facet_walk.cpp
  flatness.cpp
  grid_locator.cpp
  line_walk.cpp
  locator.cpp
  mpqp.cpp
  mpqp_problem.cpp
  online_mpc.cpp
  problem.cpp
  qp_solver.cpp
  region_points.cpp
  region_table.cpp
  seed_tree.cpp
  store.cpp
  box_feasibility.cpp
  tree_locator.cpp
)
add_library(flatmpc::index ALIAS flatmpc_index)
set_target_properties(flatmpc_index PROPERTIES EXPORT_NAME index OUTPUT_NAME flatmpc_index)
target_compile_features(flatmpc_index PUBLIC cxx_std_20)
target_include_directories(flatmpc_index PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(flatmpc_index PUBLIC Eigen3::Eigen Boost::headers)

# Install and export: find_package(flatmpc) from an install prefix or from
# the build tree gives flatmpc::index (SPEC section 7).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS flatmpc_index EXPORT flatmpcTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(FLATMPC_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/flatmpc)
install(EXPORT flatmpcTargets NAMESPACE flatmpc:: DESTINATION ${FLATMPC_CMAKE_DIR})
export(EXPORT flatmpcTargets NAMESPACE flatmpc::
  FILE ${PROJECT_BINARY_DIR}/flatmpcTargets.cmake)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/flatmpcConfig.cmake.in
  ${PROJECT_BINARY_DIR}/flatmpcConfig.cmake INSTALL_DESTINATION ${FLATMPC_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/flatmpcConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/flatmpcConfig.cmake
  ${PROJECT_BINARY_DIR}/flatmpcConfigVersion.cmake DESTINATION ${FLATMPC_CMAKE_DIR})
