// Internal to the client library: the binary TCP protocol client.
#pragma once

#include <chrono>

#include "flatmpc/api/tcp_frame.hpp"
#include "flatmpc/client/client.hpp"

namespace flatmpc::client {

class TcpClient final : public ControlClient {
 public:
  TcpClient(ServerUrl url, ClientOptions options) : url_(std::move(url)), options_(options) {}
  ~TcpClient() override;
  index::Result<Reply> control(const api::ControlQuery& q) override;
  std::string url() const override { return url_.text(); }

 private:
  index::Status connect();
  void disconnect();
  // One round trip; a broken connection is reported as kIo.
  index::Result<api::ResponseFrame> round_trip(const api::RequestFrame& f);
  // Milliseconds left before the answer's deadline (0 when past it).
  int ms_left() const;

  ServerUrl url_;
  ClientOptions options_;
  int fd_ = -1;
  std::uint32_t next_id_ = 1;
  bool timed_out_ = false;
  // options_.timeout_s after control() was called: the deadline of the whole
  // answer, connecting and reconnecting included, whatever the server's pace.
  std::chrono::steady_clock::time_point deadline_;
};

}  // namespace flatmpc::client
