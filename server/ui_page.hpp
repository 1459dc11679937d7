// Internal to the server: the ground-station page served at GET / (issue
// 19): one self-contained HTML document, compiled into the binary.
#pragma once

#include <string>

namespace flatmpc::server {

const std::string& ground_station_page();

}  // namespace flatmpc::server
