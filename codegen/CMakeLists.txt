# Code generation from a region store: the C export for flight controllers.
add_library(flatmpc_codegen STATIC c_export.cpp c_solve_export.cpp c_tables.cpp worst_case.cpp)
target_include_directories(flatmpc_codegen PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(flatmpc_codegen PUBLIC flatmpc::index)
add_library(flatmpc::codegen ALIAS flatmpc_codegen)
