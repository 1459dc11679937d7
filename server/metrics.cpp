#include "metrics.hpp"

#include <cstdio>

namespace flatmpc::server {

void Histogram::observe(double seconds) {
  std::size_t i = 0;
  while (i < kBounds.size() && seconds > kBounds[i]) ++i;
  counts_[i].fetch_add(1, std::memory_order_relaxed);
  sum_ns_.fetch_add(static_cast<long long>(seconds * 1e9), std::memory_order_relaxed);
}

void Histogram::render(const std::string& name, const std::string& labels, std::string* out) const {
  const std::string sep = labels.empty() ? "" : ",";
  long long cumulative = 0;
  char line[1024];
  for (std::size_t i = 0; i <= kBounds.size(); ++i) {
    cumulative += counts_[i].load(std::memory_order_relaxed);
    if (i < kBounds.size()) {
      std::snprintf(line, sizeof line, "%s_bucket{%s%sle=\"%g\"} %lld\n", name.c_str(),
                    labels.c_str(), sep.c_str(), kBounds[i], cumulative);
    } else {
      std::snprintf(line, sizeof line, "%s_bucket{%s%sle=\"+Inf\"} %lld\n", name.c_str(),
                    labels.c_str(), sep.c_str(), cumulative);
    }
    *out += line;
  }
  const std::string braces = labels.empty() ? "" : "{" + labels + "}";
  std::snprintf(line, sizeof line, "%s_sum%s %.9f\n%s_count%s %lld\n", name.c_str(), braces.c_str(),
                sum_ns_.load(std::memory_order_relaxed) * 1e-9, name.c_str(), braces.c_str(),
                cumulative);
  *out += line;
}

void Metrics::count_http(const std::string& endpoint, int status, double seconds) {
  std::lock_guard lock(mutex_);
  http_counts_[{endpoint, status}].fetch_add(1, std::memory_order_relaxed);
  http_latency_[endpoint].observe(seconds);
}

void Metrics::count_tcp_frame(int status) {
  if (status >= 0 && status < static_cast<int>(tcp_frames_.size()))
    tcp_frames_[status].fetch_add(1, std::memory_order_relaxed);
}

long long Metrics::http_total() const {
  std::lock_guard lock(mutex_);
  long long n = 0;
  for (const auto& [key, c] : http_counts_) n += c.load();
  return n;
}

long long Metrics::tcp_frames_total() const {
  long long n = 0;
  for (const auto& c : tcp_frames_) n += c.load();
  return n;
}

std::string Metrics::render(long long store_regions, const std::string& store_checksum,
                            long long store_bytes, const std::string& locator) const {
  std::string out;
  char line[1024];
  std::lock_guard lock(mutex_);
  out += "# HELP flatmpc_http_requests_total HTTP requests by endpoint and status.\n";
  out += "# TYPE flatmpc_http_requests_total counter\n";
  for (const auto& [key, c] : http_counts_) {
    std::snprintf(line, sizeof line,
                  "flatmpc_http_requests_total{endpoint=\"%s\",status=\"%d\"} %lld\n",
                  key.first.c_str(), key.second, c.load());
    out += line;
  }
  out += "# HELP flatmpc_http_request_duration_seconds Time from parsed request to answer.\n";
  out += "# TYPE flatmpc_http_request_duration_seconds histogram\n";
  for (const auto& [endpoint, h] : http_latency_) {
    h.render("flatmpc_http_request_duration_seconds", "endpoint=\"" + endpoint + "\"", &out);
  }
  out +=
      "# HELP flatmpc_tcp_frames_total TCP request frames by response status (0 ok, 1 outside, 2 "
      "bad).\n";
  out += "# TYPE flatmpc_tcp_frames_total counter\n";
  for (std::size_t status = 0; status < tcp_frames_.size(); ++status) {
    std::snprintf(line, sizeof line, "flatmpc_tcp_frames_total{status=\"%zu\"} %lld\n", status,
                  tcp_frames_[status].load());
    out += line;
  }
  out += "# HELP flatmpc_lookup_duration_seconds Region lookup and control evaluation.\n";
  out += "# TYPE flatmpc_lookup_duration_seconds histogram\n";
  lookup_.render("flatmpc_lookup_duration_seconds", "", &out);
  std::snprintf(line, sizeof line,
                "# TYPE flatmpc_tcp_connections gauge\nflatmpc_tcp_connections %lld\n"
                "# TYPE flatmpc_tcp_connections_refused_total counter\n"
                "flatmpc_tcp_connections_refused_total %lld\n"
                "# TYPE flatmpc_reloads_total counter\n"
                "flatmpc_reloads_total{result=\"ok\"} %lld\n"
                "flatmpc_reloads_total{result=\"refused\"} %lld\n",
                tcp_open_.load(), tcp_refused_.load(), reloads_ok_.load(), reloads_failed_.load());
  out += line;
  std::snprintf(
      line, sizeof line,
      "# HELP flatmpc_store_regions Critical regions in the store being served.\n"
      "# TYPE flatmpc_store_regions gauge\nflatmpc_store_regions %lld\n"
      "# TYPE flatmpc_store_bytes gauge\nflatmpc_store_bytes %lld\n"
      "# HELP flatmpc_store_info The store being served (checksum of its payload).\n"
      "# TYPE flatmpc_store_info gauge\nflatmpc_store_info{checksum=\"%s\",locator=\"%s\"} "
      "1\n",
      store_regions, store_bytes, store_checksum.c_str(), locator.c_str());
  out += line;
  return out;
}

}  // namespace flatmpc::server
