# Unit, property and end-to-end tests. Every case is registered with ctest
# through gtest_discover_tests.
set(FLATMPC_TEST_DEFS FLATMPC_DATA_DIR="${PROJECT_SOURCE_DIR}/data")

function(flatmpc_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE ${FLATMPC_TEST_DEFS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

flatmpc_test(index_test
  SOURCES active_set_table_test.cpp atomic_file_test.cpp flatness_test.cpp mpqp_test.cpp
    qp_solver_test.cpp online_mpc_test.cpp region_points_test.cpp line_walk_test.cpp
    seed_tree_test.cpp facet_walk_test.cpp parameter_test.cpp
  LIBS flatmpc::index flatmpc::partition)
# The index library's internal headers (the load's tables), tested directly.
target_include_directories(index_test PRIVATE ${PROJECT_SOURCE_DIR}/index)
flatmpc_test(locator_test SOURCES locator_test.cpp controller_test.cpp active_set_law_test.cpp
  LIBS flatmpc::index flatmpc::partition)
flatmpc_test(partition_test
  SOURCES config_test.cpp explorer_test.cpp feasible_set_test.cpp flat_input_set_test.cpp lp_test.cpp
    problem_kinds_test.cpp region_table_test.cpp store_test.cpp
  LIBS flatmpc::partition nlohmann_json::nlohmann_json)
# The exact oracle (CGAL) in a binary of its own: CGAL TUs are slow to compile.
flatmpc_test(cgal_oracle_test
  SOURCES qp_solver_cgal_test.cpp
  LIBS flatmpc::index flatmpc::partition CGAL::CGAL)
flatmpc_test(app_test
  SOURCES eval_command_test.cpp
  LIBS flatmpc_cli flatmpc::partition)
flatmpc_test(cli_test SOURCES cli_test.cpp LIBS flatmpc::partition nlohmann_json::nlohmann_json)
target_compile_definitions(cli_test PRIVATE FLATMPC_BINARY="$<TARGET_FILE:flatmpc>")
add_dependencies(cli_test flatmpc)

# The embeddable facade used from outside: find_package(flatmpc) from the
# build tree and from an install prefix (SPEC section 7).
# A sanitizer build's library must be used by sanitized code: Eigen's
# allocator differs under __SANITIZE_ADDRESS__.
set(FLATMPC_CONSUMER_FLAGS "")
if(FLATMPC_SANITIZE)
  set(FLATMPC_CONSUMER_FLAGS "-fsanitize=address,undefined")
endif()
add_test(NAME consumer_find_package
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.sh $<TARGET_FILE:flatmpc>
    ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/consumer
    ${CMAKE_CXX_COMPILER} "${FLATMPC_CONSUMER_FLAGS}")
set_tests_properties(consumer_find_package PROPERTIES TIMEOUT 300)

flatmpc_test(server_test SOURCES server_test.cpp
  LIBS flatmpc::server flatmpc::api flatmpc::partition PkgConfig::HTTPLIB nlohmann_json::nlohmann_json)
target_include_directories(server_test PRIVATE ${PROJECT_SOURCE_DIR}/server)
flatmpc_test(client_test SOURCES client_test.cpp
  LIBS flatmpc::client flatmpc::server flatmpc::partition)
flatmpc_test(simulator_test SOURCES simulator_test.cpp mission_test.cpp
  LIBS flatmpc::client flatmpc::server flatmpc::partition)

add_test(NAME figures_script
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/figures_smoke_test.sh $<TARGET_FILE:flatmpc>
    ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/figures)
set_tests_properties(figures_script PROPERTIES TIMEOUT 300)

# The ground-station page in headless Chromium while the vehicle client
# flies over TCP (issue 19); skipped (77) when Chromium is missing.
add_test(NAME ground_station_in_chromium
  COMMAND bash -c "sed 's/\"Np\": 3/\"Np\": 2/' ${PROJECT_SOURCE_DIR}/data/paper.json > gs_np2.json && $<TARGET_FILE:flatmpc> build --config gs_np2.json --out gs_np2.fmpc --threads 1 > /dev/null && ${CMAKE_CURRENT_SOURCE_DIR}/ground_station_test.sh $<TARGET_FILE:flatmpc> gs_np2.fmpc gs_np2.json"
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(ground_station_in_chromium PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)

# scripts/cluster.sh: 3 replicas behind nginx, one SIGKILLed under HTTP load and
# under a flying vehicle, and a rolling reload under batch load (issue 18);
# skipped (77) when nginx or its stream module is missing.
add_test(NAME cluster_behind_nginx
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/cluster_test.py $<TARGET_FILE:flatmpc>
    ${PROJECT_SOURCE_DIR}/data/paper.json)
set_tests_properties(cluster_behind_nginx PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77)

# The coverage certificate and the invariants on the paper's store (built once
# per binary, shared through store_fixture.hpp).
flatmpc_test(coverage_test SOURCES coverage_test.cpp
  LIBS flatmpc::index flatmpc::partition)

# The exported C controller, compiled by the host's C compiler.
find_program(FLATMPC_HOST_CC NAMES cc gcc clang REQUIRED)
flatmpc_test(c_export_test SOURCES c_export_test.cpp
  LIBS flatmpc::codegen flatmpc::partition)
target_compile_definitions(c_export_test PRIVATE FLATMPC_C_COMPILER="${FLATMPC_HOST_CC}")
# The exporter's tables (c_tables.hpp), the reference for the runtime's.
target_include_directories(c_export_test PRIVATE ${PROJECT_SOURCE_DIR}/codegen)
flatmpc_test(c_solve_export_test SOURCES c_solve_export_test.cpp
  LIBS flatmpc::codegen flatmpc::partition)
target_compile_definitions(c_solve_export_test PRIVATE FLATMPC_C_COMPILER="${FLATMPC_HOST_CC}")

# The workload tool says why it cannot write, instead of printing its
# summary and failing silently (a missing --out folder, a negative count).
add_test(NAME embedded.workload_refuses_a_missing_folder
  COMMAND flatmpc_embedded_workload --store ${PROJECT_SOURCE_DIR}/data/does-not-matter.fmpc
    --out ${CMAKE_BINARY_DIR}/no-such-folder)
set_tests_properties(embedded.workload_refuses_a_missing_folder PROPERTIES
  PASS_REGULAR_EXPRESSION "Directory does not exist")
add_test(NAME embedded.workload_refuses_a_negative_count
  COMMAND flatmpc_embedded_workload --store x.fmpc --out ${CMAKE_BINARY_DIR} --uniform -1)
set_tests_properties(embedded.workload_refuses_a_negative_count PROPERTIES
  PASS_REGULAR_EXPRESSION "--uniform: Value -1 not in range")

# The float export on the STM32F405 under QEMU (scripts/embedded.sh): the
# firmware's answers against the library's, and the footprint and
# instruction targets (counts, not time: -icount makes them deterministic). Needs the Arm toolchain and QEMU
# (scripts/setup.sh installs them); not under the sanitizers, which do not
# reach the generated C and make building the paper's store take minutes.
find_program(FLATMPC_ARM_GCC arm-none-eabi-gcc)
find_program(FLATMPC_QEMU_ARM qemu-system-arm)
if(FLATMPC_ARM_GCC AND FLATMPC_QEMU_ARM AND NOT FLATMPC_SANITIZE AND NOT FLATMPC_TSAN)
  add_test(NAME embedded.paper_on_stm32f405
    COMMAND ${PROJECT_SOURCE_DIR}/scripts/embedded.sh --build-dir ${CMAKE_BINARY_DIR}
      --store ${CMAKE_BINARY_DIR}/embedded_paper.fmpc --out ${CMAKE_BINARY_DIR}/out/embedded.json
      --check-targets)
  set_tests_properties(embedded.paper_on_stm32f405 PROPERTIES TIMEOUT 900)
endif()
