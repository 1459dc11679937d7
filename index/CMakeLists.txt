# flatmpc::index — the runtime core: problem data, flatness maps, the condensed
# mpQP, the dense QP solver (online MPC). Eigen and Boost only.
add_library(flatmpc_index
  active_set_law.cpp
  explicit_mpc.cpp
  flatness.cpp
  locator.cpp
  mpqp.cpp
  online_mpc.cpp
  problem.cpp
  qp_solver.cpp
  store.cpp
  tree_locator.cpp
)
add_library(flatmpc::index ALIAS flatmpc_index)
set_target_properties(flatmpc_index PROPERTIES EXPORT_NAME index OUTPUT_NAME flatmpc_index)
target_compile_features(flatmpc_index PUBLIC cxx_std_20)
target_include_directories(flatmpc_index PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(flatmpc_index PUBLIC Eigen3::Eigen Boost::headers)
