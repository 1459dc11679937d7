# flatmpc::api — wire formats (JSON bodies; later the binary TCP frames) shared
# by the CLI, the server and the clients.
add_library(flatmpc_api json_codec.cpp store_json.cpp tcp_frame.cpp)
add_library(flatmpc::api ALIAS flatmpc_api)
set_target_properties(flatmpc_api PROPERTIES EXPORT_NAME api)
target_compile_features(flatmpc_api PUBLIC cxx_std_20)
target_include_directories(flatmpc_api PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(flatmpc_api PUBLIC flatmpc::index nlohmann_json::nlohmann_json)
