cmake_minimum_required(VERSION 3.20)
project(flatmpc VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# The Python module (python/, not in the sanitizer builds) links the static
# libraries into a shared object.
if(NOT (FLATMPC_SANITIZE OR FLATMPC_TSAN OR FLATMPC_FUZZ))
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

option(FLATMPC_BUILD_TESTS "Build the test suite" ON)
option(FLATMPC_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(FLATMPC_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(FLATMPC_TSAN "Build with ThreadSanitizer (the concurrency tests)" OFF)
option(FLATMPC_FUZZ "Build the libFuzzer targets (clang; implies the sanitizers)" OFF)

add_compile_options(-Wall -Wextra)
if(FLATMPC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(FLATMPC_SANITIZE OR FLATMPC_TSAN OR FLATMPC_FUZZ)
  # Tests that take minutes under a sanitizer (and add no coverage there) skip.
  add_compile_definitions(FLATMPC_SANITIZED_BUILD)
endif()
if(FLATMPC_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
if(FLATMPC_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "FLATMPC_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # Coverage instrumentation everywhere; -fsanitize=fuzzer links the fuzz
  # binaries only (fuzz/CMakeLists.txt).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined)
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
add_subdirectory(codegen)
add_subdirectory(api)
add_subdirectory(server)
add_subdirectory(clients)
add_subdirectory(app)
add_subdirectory(embedded)


if(FLATMPC_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)
  enable_testing()
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(FLATMPC_BUILD_TESTS OR FLATMPC_FUZZ)
  enable_testing()
  add_subdirectory(fuzz)
endif()

if(FLATMPC_BUILD_BENCHMARKS)
  find_package(benchmark CONFIG REQUIRED)
  add_subdirectory(bench)
endif()

# The Python package (python/): pybind11 from Debian's pybind11-dev. Its
# module links the static libraries, so they are position-independent.
if(NOT (FLATMPC_SANITIZE OR FLATMPC_TSAN OR FLATMPC_FUZZ))
  # Debian's interpreter (with python3-numpy and python3-pytest), not one a
  # version manager put first on PATH; -DPYTHON_EXECUTABLE=... chooses another.
  if(NOT DEFINED PYTHON_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python for the flatmpc module")
  endif()
  find_package(pybind11 CONFIG)
  if(pybind11_FOUND)
    add_subdirectory(python)
  else()
    message(STATUS "pybind11 not found: no Python package (scripts/setup.sh installs pybind11-dev)")
  endif()
endif()
