// Runs one piece of work on several threads, the calling one included, and
// waits for all. Used where the work splits into independent items taken
// from a shared counter (the loader's laws, the explorer's rounds, the
// coverage certificate).
//
// work(true) runs on the calling thread (the one that may report progress),
// work(false) on each other thread. A thread that cannot be started
// (std::system_error: out of threads or memory) is not an error: fewer
// threads do the same work, so no exception leaves this function from
// starting them. Exceptions thrown by work itself are the caller's.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <functional>
#include <system_error>
#include <thread>
#include <vector>

namespace flatmpc::index {

// threads <= 0: all cores.
inline int resolve_threads(int threads) {
  return threads > 0 ? threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

inline void run_on_threads(int threads, const std::function<void(bool calling_thread)>& work) {
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) {
    try {
      pool.emplace_back(work, false);
    } catch (const std::system_error&) {
      break;
    }
  }
  work(true);
  for (auto& th : pool) th.join();
}

// fn(k) for every k in [first, last), split over the cores (at most 8; one
// thread for fewer than 1024 items) in chunks taken from a shared counter.
template <class Fn>
void parallel_for(std::size_t first, std::size_t last, std::size_t chunk, Fn&& fn) {
  std::atomic<std::size_t> next{first};
  const int threads = last - first < 1024 ? 1 : std::min(8, resolve_threads(0));
  run_on_threads(threads, [&](bool) {
    for (std::size_t k; (k = next.fetch_add(chunk)) < last;) {
      for (std::size_t i = k; i < std::min(last, k + chunk); ++i) fn(i);
    }
  });
}

}  // namespace flatmpc::index
