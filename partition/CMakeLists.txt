# flatmpc::partition — offline: configuration, S_v (CGAL), and later the mpQP
# explorer. CGAL and nlohmann-json stay private to this layer.
add_library(flatmpc_partition
  config.cpp
  flat_input_set.cpp
)
add_library(flatmpc::partition ALIAS flatmpc_partition)
set_target_properties(flatmpc_partition PROPERTIES EXPORT_NAME partition)
target_compile_features(flatmpc_partition PUBLIC cxx_std_20)
target_include_directories(flatmpc_partition PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(flatmpc_partition
  PUBLIC flatmpc::index
  PRIVATE CGAL::CGAL nlohmann_json::nlohmann_json)
