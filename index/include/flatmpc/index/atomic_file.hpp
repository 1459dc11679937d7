// Writing a file so that readers see the old content or the new, never a
// part: a temporary file in the same folder, flushed to disk, then renamed.
#pragma once

#include <string>
#include <string_view>

#include "flatmpc/index/status.hpp"

namespace flatmpc::index {

// kIo with a one-line message naming path and the cause (unwritable folder,
// full disk, ...); the temporary file is removed on failure.
Status write_file_atomically(const std::string& path, std::string_view bytes);

}  // namespace flatmpc::index
