# flatmpc::client — HTTP and TCP clients of the control server.
add_library(flatmpc_client answer_check.cpp control_sources.cpp http_client.cpp mission.cpp
  simulator.cpp tcp_client.cpp)
add_library(flatmpc::client ALIAS flatmpc_client)
target_compile_features(flatmpc_client PUBLIC cxx_std_20)
target_include_directories(flatmpc_client PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(flatmpc_client PUBLIC flatmpc::api PRIVATE PkgConfig::HTTPLIB)
