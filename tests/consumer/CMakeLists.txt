# A project outside flatmpc that uses it the way a vehicle's software would:
# find_package(flatmpc), link flatmpc::index, include <flatmpc/flatmpc.hpp>.
cmake_minimum_required(VERSION 3.20)
project(flatmpc_consumer LANGUAGES CXX)
find_package(flatmpc REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE flatmpc::index)
