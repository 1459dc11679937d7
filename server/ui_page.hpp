// Internal to the server: the ground-station page served at GET / (issue
// 19), its script at GET /ui.js and the Content-Security-Policy both are
// sent with (issue 29: no inline script runs, so a name a client sent that
// reached the page as markup could not run either; the script writes such
// names as text nodes), compiled into the binary.
#pragma once

#include <string>

namespace flatmpc::server {

const std::string& ground_station_page();
const std::string& ground_station_script();
const char* ground_station_policy();

}  // namespace flatmpc::server
