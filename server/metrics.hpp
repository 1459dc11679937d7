// Internal to the server: counters and latency histograms, written by every
// worker thread, rendered in the Prometheus text format for GET /metrics.
#pragma once

#include <array>
#include <atomic>
#include <map>
#include <mutex>
#include <string>

namespace flatmpc::server {

// Cumulative histogram of durations in seconds with fixed buckets.
class Histogram {
 public:
  static constexpr std::array<double, 14> kBounds = {
      1e-7, 2.5e-7, 5e-7, 1e-6, 2.5e-6, 1e-5, 2.5e-5, 5e-5, 1e-4, 2.5e-4, 1e-3, 1e-2, 0.1, 1.0};
  void observe(double seconds);
  // Appends the _bucket, _sum and _count lines of name{labels}.
  void render(const std::string& name, const std::string& labels, std::string* out) const;

 private:
  std::array<std::atomic<long long>, kBounds.size() + 1> counts_{};
  std::atomic<long long> sum_ns_{0};
};

class Metrics {
 public:
  void count_http(const std::string& endpoint, int status, double seconds);
  void count_tcp_frame(int status);
  void observe_lookup(double seconds) { lookup_.observe(seconds); }
  void tcp_connection_opened() { ++tcp_open_; }
  void tcp_connection_closed() { --tcp_open_; }
  void tcp_connection_refused() { ++tcp_refused_; }
  void count_reload(bool ok) { ++(ok ? reloads_ok_ : reloads_failed_); }

  long long http_total() const;
  long long tcp_frames_total() const;
  long long tcp_refused() const { return tcp_refused_; }
  long long reloads_ok() const { return reloads_ok_; }
  long long reloads_failed() const { return reloads_failed_; }

  // The whole exposition; store_* describe the store being served.
  std::string render(long long store_regions, const std::string& store_checksum,
                     long long store_bytes, const std::string& locator) const;

 private:
  mutable std::mutex mutex_;  // guards the maps' shapes (entries are atomic)
  std::map<std::pair<std::string, int>, std::atomic<long long>> http_counts_;
  std::map<std::string, Histogram> http_latency_;
  std::array<std::atomic<long long>, 3> tcp_frames_{};  // by status 0, 1, 2
  Histogram lookup_;
  std::atomic<long long> tcp_open_{0}, tcp_refused_{0}, reloads_ok_{0}, reloads_failed_{0};
};

}  // namespace flatmpc::server
