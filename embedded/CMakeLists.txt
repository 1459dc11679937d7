# The embedded check's host side (scripts/embedded.sh): the workload the
# firmware runs, with the library's answers. The firmware itself (firmware/)
# is cross-compiled by the script with arm-none-eabi-gcc.
add_executable(flatmpc_embedded_workload workload.cpp)
target_link_libraries(flatmpc_embedded_workload PRIVATE flatmpc::index CLI11::CLI11)
