# Google Benchmark programs (not tests: no timing is asserted anywhere).
add_executable(qp_solver_benchmark qp_solver_benchmark.cpp)
target_link_libraries(qp_solver_benchmark PRIVATE flatmpc::index flatmpc::partition benchmark::benchmark)
target_compile_definitions(qp_solver_benchmark PRIVATE FLATMPC_DATA_DIR="${PROJECT_SOURCE_DIR}/data")

add_executable(locator_benchmark locator_benchmark.cpp)
target_link_libraries(locator_benchmark PRIVATE flatmpc::index benchmark::benchmark)
target_compile_definitions(locator_benchmark PRIVATE FLATMPC_DATA_DIR="${PROJECT_SOURCE_DIR}/data")

# Server load (HTTP keep-alive and TCP latency and throughput); not a test.
add_executable(server_load server_load.cpp)
target_link_libraries(server_load PRIVATE flatmpc::server flatmpc::api PkgConfig::HTTPLIB Threads::Threads)
target_compile_definitions(server_load PRIVATE FLATMPC_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
