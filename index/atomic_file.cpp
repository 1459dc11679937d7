#include "flatmpc/index/atomic_file.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

namespace flatmpc::index {

Status write_file_atomically(const std::string& path, std::string_view bytes) {
  const std::filesystem::path target(path);
  std::string tmp_name = ".";
  tmp_name += target.filename().string();
  tmp_name += ".tmp.";
  tmp_name += std::to_string(::getpid());
  const std::filesystem::path tmp = target.parent_path() / tmp_name;
  {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f)
      return make_error(ErrorCode::kIo,
                        path + ": cannot create " + tmp.string() + ": " + std::strerror(errno));
    const bool written = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
    const bool flushed = std::fflush(f) == 0 && ::fsync(fileno(f)) == 0;
    const int saved = errno;
    const bool closed = std::fclose(f) == 0;
    if (!written || !flushed || !closed) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      return make_error(ErrorCode::kIo,
                        path + ": write failed: " + std::strerror(saved ? saved : EIO));
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, target, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    return make_error(ErrorCode::kIo,
                      path + ": cannot rename the new file into place: " + ec.message());
  }
  return Ok{};
}

}  // namespace flatmpc::index
