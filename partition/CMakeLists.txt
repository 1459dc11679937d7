# flatmpc::partition — offline: configuration, S_v (CGAL), and later the mpQP
# explorer. CGAL and nlohmann-json stay private to this layer.
add_library(flatmpc_partition
  builder.cpp
  config.cpp
  coverage.cpp
  feasible_set.cpp
  flat_input_set.cpp
  explorer.cpp
  lp.cpp
  validator.cpp
)
add_library(flatmpc::partition ALIAS flatmpc_partition)
set_target_properties(flatmpc_partition PROPERTIES EXPORT_NAME partition)
target_compile_features(flatmpc_partition PUBLIC cxx_std_20)
target_include_directories(flatmpc_partition PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(flatmpc_partition
  PUBLIC flatmpc::index
  PRIVATE CGAL::CGAL nlohmann_json::nlohmann_json)
target_link_libraries(flatmpc_partition PUBLIC Threads::Threads)

# GLPK: the builder's fallback LP solver (no CMake or pkg-config file).
find_path(GLPK_INCLUDE_DIR glpk.h REQUIRED)
find_library(GLPK_LIBRARY glpk REQUIRED)
target_include_directories(flatmpc_partition PRIVATE ${GLPK_INCLUDE_DIR})
target_link_libraries(flatmpc_partition PRIVATE ${GLPK_LIBRARY})
