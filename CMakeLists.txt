cmake_minimum_required(VERSION 3.20)
project(flatmpc VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(FLATMPC_BUILD_TESTS "Build the test suite" ON)
option(FLATMPC_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(FLATMPC_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

add_compile_options(-Wall -Wextra)
if(FLATMPC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Eigen before CGAL: CGAL adds its own module path (see shared/DEPENDENCIES.md).
find_package(Eigen3 3.3 CONFIG REQUIRED)
find_package(Boost 1.74 CONFIG REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(Threads REQUIRED)
# Debian's cpp-httplib is a compiled library with a .pc file (DEPENDENCIES.md).
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
find_package(CGAL CONFIG REQUIRED)
include(CGAL_Eigen3_support)

add_subdirectory(index)
add_subdirectory(partition)
add_subdirectory(api)
add_subdirectory(server)
add_subdirectory(clients)
add_subdirectory(app)

if(FLATMPC_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)
  enable_testing()
  include(GoogleTest)
  add_subdirectory(tests)
endif()

if(FLATMPC_BUILD_BENCHMARKS)
  find_package(benchmark CONFIG REQUIRED)
  add_subdirectory(bench)
endif()
