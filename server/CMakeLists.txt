# flatmpc::server — HTTP (Boost.Beast) and binary TCP over one loaded store.
add_library(flatmpc_server
  http_service.cpp
  http_transport.cpp
  log.cpp
  metrics.cpp
  server.cpp
  server_state.cpp
  slice.cpp
  tcp_service.cpp
  ui_page.cpp
  vehicles.cpp
)
add_library(flatmpc::server ALIAS flatmpc_server)
target_compile_features(flatmpc_server PUBLIC cxx_std_20)
target_include_directories(flatmpc_server PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(flatmpc_server
  PUBLIC flatmpc::index
  PRIVATE flatmpc::api Boost::headers Threads::Threads)
