# The one `flatmpc` binary (CLI11 subcommands). The command logic lives in a
# small library so that tests can drive it in-process.
add_library(flatmpc_cli STATIC
  bench_command.cpp
  bench_general.cpp
  build_command.cpp
  cli_util.cpp
  eval_command.cpp
  export_command.cpp
  info_command.cpp
  query_command.cpp
  serve_command.cpp
  sim_command.cpp
  verify_command.cpp
)
target_include_directories(flatmpc_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(flatmpc_cli PUBLIC flatmpc::api flatmpc::index flatmpc::partition
  flatmpc::codegen flatmpc::server flatmpc::client)

add_executable(flatmpc main.cpp)
target_link_libraries(flatmpc PRIVATE flatmpc_cli CLI11::CLI11)
