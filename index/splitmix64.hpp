// Internal to the index library: SplitMix64 (Steele, Lea and Flood, 2014), a
// small fixed-seed generator for what a load samples or keys. It is fast
// (a few instructions a draw; std::mt19937_64 with a uniform distribution
// was a fifth of the grid's build) and gives the same stream on every
// platform, which the standard distributions do not promise.
#pragma once

#include <cstdint>

namespace flatmpc::index::internal {

class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1), from the top 53 bits.
  double unit() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

 private:
  std::uint64_t state_;
};

}  // namespace flatmpc::index::internal
