// Replays every file under the given folders through the fuzz target, so
// each target's seed corpus and the inputs that once crashed it run as an
// ordinary test (under the sanitizer build too). Exit 0 when all ran; a
// crash or sanitizer report fails the test by itself.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include "fuzz_target.hpp"

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  long long files = 0, bytes = 0;
  for (int i = 1; i < argc; ++i) {
    std::error_code ec;
    if (!fs::is_directory(argv[i], ec)) {
      std::fprintf(stderr, "corpus folder %s does not exist\n", argv[i]);
      return 1;
    }
    for (const auto& entry : fs::recursive_directory_iterator(argv[i])) {
      if (!entry.is_regular_file()) continue;
      std::ifstream in(entry.path(), std::ios::binary);
      const std::vector<char> text((std::istreambuf_iterator<char>(in)),
                                   std::istreambuf_iterator<char>());
      LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(text.data()), text.size());
      ++files;
      bytes += static_cast<long long>(text.size());
    }
  }
  if (files == 0) {
    std::fprintf(stderr, "no corpus files found\n");
    return 1;
  }
  std::printf("%lld inputs (%lld bytes) ran without a finding\n", files, bytes);
  return 0;
}
