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
  // Connects within min(connect_timeout_s, until).
  index::Status connect(std::chrono::steady_clock::time_point until);
  void disconnect();
  // One round trip, waiting for the answer until `until`; a broken
  // connection or no answer by then is kIo.
  index::Result<api::ResponseFrame> round_trip(const api::RequestFrame& f,
                                               std::chrono::steady_clock::time_point until);

  ServerUrl url_;
  ClientOptions options_;
  int fd_ = -1;
  std::uint32_t next_id_ = 1;
};

}  // namespace flatmpc::client
