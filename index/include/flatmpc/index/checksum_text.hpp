// A store's checksum as every face of flatmpc shows it: 16 lower-case hex
// digits (flatmpc info and build, GET /v1/store, /metrics, the C export's
// header, Python's build()). One place, so the faces cannot disagree.
#pragma once

#include <cstdint>
#include <string>

namespace flatmpc::index {

std::string checksum_text(std::uint64_t checksum);

}  // namespace flatmpc::index
