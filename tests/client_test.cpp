// The client library against a real server on loopback (both protocols
// answer as the embedded facade does), and against servers that misbehave:
// gone, silent, answering garbage. Every wait is bounded by the clients'
// timeouts.
#include "flatmpc/client/client.hpp"
#include "flatmpc/client/answer_check.hpp"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <random>
#include <thread>

#include "flatmpc/api/tcp_frame.hpp"
#include "flatmpc/client/control_sources.hpp"
#include "flatmpc/flatmpc.hpp"
#include "flatmpc/index/flatness.hpp"
#include "flatmpc/server/server.hpp"
#include "server_fixture.hpp"

namespace flatmpc {
namespace {

using client::ServerUrl;

using testing::start_server;

ServerUrl url(ServerUrl::Scheme scheme, int port) {
  ServerUrl u;
  u.scheme = scheme;
  u.host = "127.0.0.1";
  u.port = port;
  return u;
}

// A socket bound to a free loopback port, and the thread that serves it.
// stop() shuts the socket (ending a blocked accept) and joins; a derived
// class calls it in its destructor, before its own members go.
class Listener {
 public:
  Listener() {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
  }
  ~Listener() { stop(); }
  void stop() {
    if (fd_ < 0) return;
    ::shutdown(fd_, SHUT_RDWR);
    if (thread_.joinable()) thread_.join();
    ::close(fd_);
    fd_ = -1;
  }
  Listener(const Listener&) = delete;
  Listener& operator=(const Listener&) = delete;
  int port() const { return port_; }

 protected:
  int fd_ = -1, port_ = 0;
  std::thread thread_;
};

// A listening socket that accepts and then does whatever `behave` says.
class FakeServer : public Listener {
 public:
  explicit FakeServer(std::function<void(int)> behave) {
    ::listen(fd_, 4);
    thread_ = std::thread([this, behave] {
      const int c = ::accept(fd_, nullptr, nullptr);
      if (c >= 0) {
        behave(c);
        ::close(c);
      }
    });
  }
  ~FakeServer() { stop(); }
};

TEST(Client, ParsesServerUrls) {
  auto t = client::parse_server_url("tcp://127.0.0.1:9090");
  ASSERT_TRUE(t);
  EXPECT_EQ(t.value().scheme, ServerUrl::Scheme::kTcp);
  EXPECT_EQ(t.value().port, 9090);
  auto h = client::parse_server_url("http://localhost:8080/");
  ASSERT_TRUE(h);
  EXPECT_EQ(h.value().host, "localhost");
  EXPECT_EQ(h.value().text(), "http://localhost:8080");
  for (const char* bad : {"localhost:80", "ftp://h:1", "http://h", "http://h:0", "tcp://h:99999",
                          "tcp://:80", "http://h:8x"}) {
    EXPECT_FALSE(client::parse_server_url(bad)) << bad;
  }
}

TEST(Client, BothProtocolsAnswerAsTheEmbeddedFacade) {
  auto s = start_server();
  ASSERT_TRUE(s);
  const Controller embedded = Controller::open(testing::store_with_horizon(2)).value();
  auto tcp = client::make_client(url(ServerUrl::Scheme::kTcp, s->tcp_port()));
  auto http = client::make_client(url(ServerUrl::Scheme::kHttp, s->http_port()));
  std::mt19937_64 rng(17);
  int inside = 0;
  for (int i = 0; i < 300; ++i) {
    api::ControlQuery q;
    q.x = testing::random_state_in_box(rng);
    q.psi = 0.01 * i;
    Control want;
    const EvalStatus st = embedded.evaluate(q.x, q.psi, &want);
    for (auto* c : {tcp.get(), http.get()}) {
      auto r = c->control(q);
      ASSERT_TRUE(r) << c->url() << ": " << r.error().message;
      ASSERT_EQ(r.value().status, st) << c->url();
      if (st != EvalStatus::kOk) continue;
      EXPECT_EQ(r.value().control.region, want.region) << c->url();
      EXPECT_NEAR(r.value().control.u.thrust, want.u.thrust, 1e-12) << c->url();
      EXPECT_NEAR(r.value().control.u.pitch, want.u.pitch, 1e-12) << c->url();
      EXPECT_NEAR(r.value().control.cost, want.cost, 1e-9) << c->url();
    }
    inside += st == EvalStatus::kOk;
  }
  EXPECT_GT(inside, 100);
  // HTTP carries the plan and nearest mode.
  api::ControlQuery far;
  far.x << 1.5, 1.5, 1.5, 1, 1, 1;
  far.mode = LookupMode::kNearest;
  auto r = http->control(far);
  ASSERT_TRUE(r);
  EXPECT_TRUE(r.value().control.fallback);
  EXPECT_EQ(r.value().control.sequence.size(), 6);
  // TCP's frame has no field for the mode: refused in words, not answered
  // strict (it once came back outside_feasible_set as a strict query), and
  // the connection goes on answering.
  auto t = tcp->control(far);
  ASSERT_FALSE(t) << "a nearest-mode query answered over TCP";
  EXPECT_NE(t.error().message.find("nearest mode is not in the TCP protocol"), std::string::npos)
      << t.error().message;
  EXPECT_TRUE(tcp->control(api::ControlQuery{}));
  // A non-finite state: HTTP cannot even encode it as JSON numbers (null),
  // TCP gets status 2; both are errors, and the clients go on working.
  api::ControlQuery nan;
  nan.x(0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(tcp->control(nan));
  EXPECT_FALSE(http->control(nan));
  EXPECT_TRUE(tcp->control(api::ControlQuery{}));
  EXPECT_TRUE(http->control(api::ControlQuery{}));
  // A name that is not UTF-8 (a caller's bytes): the encoder once threw
  // nlohmann's type_error out of a call that promises a Result.
  api::ControlQuery named;
  named.vehicle = std::string("\xff\xfe drone");
  index::Result<client::Reply> answer = index::make_error(index::ErrorCode::kIo, "not asked");
  EXPECT_NO_THROW(answer = http->control(named));
  EXPECT_TRUE(http->control(api::ControlQuery{}));
}

TEST(Client, ServerGoneIsAnErrorAndAReturnIsReconnected) {
  auto s = start_server();
  ASSERT_TRUE(s);
  const int tcp_port = s->tcp_port(), http_port = s->http_port();
  client::ClientOptions o;
  o.timeout_s = 1.0;
  auto tcp = client::make_client(url(ServerUrl::Scheme::kTcp, tcp_port), o);
  auto http = client::make_client(url(ServerUrl::Scheme::kHttp, http_port), o);
  ASSERT_TRUE(tcp->control(api::ControlQuery{}));
  ASSERT_TRUE(http->control(api::ControlQuery{}));
  s.reset();  // the server goes away
  auto t = tcp->control(api::ControlQuery{});
  ASSERT_FALSE(t);
  EXPECT_NE(t.error().message.find("tcp://127.0.0.1:" + std::to_string(tcp_port)),
            std::string::npos)
      << t.error().message;
  auto h = http->control(api::ControlQuery{});
  ASSERT_FALSE(h);
  EXPECT_NE(h.error().message.find("http://127.0.0.1:"), std::string::npos);
  // Nothing listens on a port that was just freed: connection refused.
  auto refused = client::make_client(url(ServerUrl::Scheme::kTcp, tcp_port), o);
  auto e = refused->control(api::ControlQuery{});
  ASSERT_FALSE(e);
  EXPECT_NE(e.error().message.find("cannot connect"), std::string::npos) << e.error().message;
}

TEST(Client, SilentAndGarbageServersAreErrorsWithinTheTimeout) {
  client::ClientOptions o;
  o.timeout_s = 0.3;
  {
    FakeServer silent([](int fd) {
      std::uint8_t b[64];
      ::recv(fd, b, sizeof b, 0);
      std::this_thread::sleep_for(std::chrono::milliseconds(800));
    });
    const auto start = std::chrono::steady_clock::now();
    auto c = client::make_client(url(ServerUrl::Scheme::kTcp, silent.port()), o);
    auto r = c->control(api::ControlQuery{});
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("no answer within"), std::string::npos) << r.error().message;
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(3));
  }
  {
    FakeServer garbage([](int fd) {
      std::uint8_t b[64];
      ::recv(fd, b, sizeof b, 0);
      std::uint8_t junk[72];
      std::memset(junk, 0xab, sizeof junk);
      ::send(fd, junk, sizeof junk, MSG_NOSIGNAL);
    });
    auto c = client::make_client(url(ServerUrl::Scheme::kTcp, garbage.port()), o);
    auto r = c->control(api::ControlQuery{});
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, index::ErrorCode::kCorrupt);
  }
  {
    FakeServer not_json([](int fd) {
      char b[4096];
      ::recv(fd, b, sizeof b, 0);
      const std::string answer =
          "HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: 7\r\n"
          "Connection: close\r\n\r\n{\"a\":1}";
      ::send(fd, answer.data(), answer.size(), MSG_NOSIGNAL);
    });
    auto c = client::make_client(url(ServerUrl::Scheme::kHttp, not_json.port()), o);
    auto r = c->control(api::ControlQuery{});
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, index::ErrorCode::kCorrupt);
    EXPECT_NE(r.error().message.find("not a control answer"), std::string::npos);
  }
}

// --timeout is a deadline for the whole answer, whatever the server's pace
// or size (issue 29, item 3): a server dribbling a byte every 0.2 s once
// kept a 2 s request going for 21 s, and one announcing a 2 GiB body made
// `query` grow to 8.2 GB. Each fake stops when the client hangs up.
TEST(Client, DribblingAndHugeAnswersEndAtTheDeadline) {
  client::ClientOptions o;
  o.timeout_s = 0.5;
  using Clock = std::chrono::steady_clock;
  auto dribble = [](const std::string& bytes, bool read_frame) {
    return [bytes, read_frame](int fd) {
      std::uint8_t in[4096];
      ::recv(fd, in, read_frame ? api::kRequestBytes : sizeof in, read_frame ? MSG_WAITALL : 0);
      for (char c : bytes) {
        if (::send(fd, &c, 1, MSG_NOSIGNAL) != 1) return;  // the client hung up
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
      }
    };
  };
  const std::string http_answer =
      "HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: 120\r\n\r\n" +
      std::string(120, ' ');
  api::ResponseFrame frame;
  const auto frame_bytes = api::encode(frame);
  for (const auto& [scheme, bytes] : std::vector<std::pair<ServerUrl::Scheme, std::string>>{
           {ServerUrl::Scheme::kHttp, http_answer},
           {ServerUrl::Scheme::kTcp, std::string(frame_bytes.begin(), frame_bytes.end())}}) {
    FakeServer slow(dribble(bytes, scheme == ServerUrl::Scheme::kTcp));
    auto c = client::make_client(url(scheme, slow.port()), o);
    const auto t0 = Clock::now();
    auto r = c->control(api::ControlQuery{});
    const double took = std::chrono::duration<double>(Clock::now() - t0).count();
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("no answer within"), std::string::npos) << r.error().message;
    EXPECT_LT(took, 1.5) << c->url();  // 0.5 s and the last read in flight
  }
  FakeServer huge([](int fd) {
    char in[4096];
    ::recv(fd, in, sizeof in, 0);
    const std::string head =
        "HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: 2147483648\r\n\r\n{";
    ::send(fd, head.data(), head.size(), MSG_NOSIGNAL);
    ::recv(fd, in, sizeof in, 0);  // until the client hangs up
  });
  auto c = client::make_client(url(ServerUrl::Scheme::kHttp, huge.port()), o);
  const auto t0 = Clock::now();
  auto r = c->control(api::ControlQuery{});
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("larger than"), std::string::npos) << r.error().message;
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 0.5);
}

// A front between the client and a real server: it listens only after
// listen_after (connections before are refused, as while nginx restarts),
// holds the first connection without answering when hang_first (a replica
// SIGSTOPped behind the front), and relays the next one to the server.
class Front : public Listener {
 public:
  Front(int target_port, bool hang_first, std::chrono::milliseconds listen_after)
      : target_(target_port) {
    if (listen_after.count() == 0) ::listen(fd_, 8);
    thread_ = std::thread([this, hang_first, listen_after] {
      if (listen_after.count() > 0) {
        std::this_thread::sleep_for(listen_after);
        ::listen(fd_, 8);
      }
      const int held = hang_first ? ::accept(fd_, nullptr, nullptr) : -1;
      const int c = ::accept(fd_, nullptr, nullptr);
      if (c >= 0) relay(c);
      if (c >= 0) ::close(c);
      if (held >= 0) ::close(held);
    });
  }
  ~Front() { stop(); }

 private:
  // Bytes both ways until either side closes (at most 3 s).
  void relay(int c) {
    const int s = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(target_));
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    if (::connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
      const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(3);
      char buf[4096];
      for (bool open = true; open && std::chrono::steady_clock::now() < end;) {
        pollfd p[2] = {{c, POLLIN, 0}, {s, POLLIN, 0}};
        if (::poll(p, 2, 100) <= 0) continue;
        for (int i = 0; i < 2 && open; ++i) {
          if (!(p[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
          const ssize_t n = ::recv(p[i].fd, buf, sizeof buf, 0);
          open = n > 0 && ::send(p[1 - i].fd, buf, static_cast<size_t>(n), MSG_NOSIGNAL) == n;
        }
      }
    }
    ::close(s);
  }
  int target_ = 0;
};

// Issue 29, item 4: answers are pure, so a query that a hung replica holds
// is sent again on a new connection within the deadline (behind the front,
// to another replica), and a front that refuses connections while it
// restarts is tried again. Without resends the same query has no answer.
TEST(Client, AHungOrRestartingFrontIsAskedAgainWithinTheDeadline) {
  auto s = start_server();
  ASSERT_TRUE(s);
  for (const auto scheme : {ServerUrl::Scheme::kTcp, ServerUrl::Scheme::kHttp}) {
    const int target = scheme == ServerUrl::Scheme::kTcp ? s->tcp_port() : s->http_port();
    client::ClientOptions o;
    o.timeout_s = 1.5;
    o.resend_after_s = 0.1;
    {
      Front hung(target, true, std::chrono::milliseconds(0));
      auto c = client::make_client(url(scheme, hung.port()), o);
      auto r = c->control(api::ControlQuery{});
      ASSERT_TRUE(r) << c->url() << ": " << r.error().message;
      EXPECT_GE(r.value().control.region, 0);
    }
    {
      // Only the deadline bounds the attempts here. With the default count
      // (16 refused connections, 25 ms apart, about 0.4 s) a front whose
      // thread ran late on a loaded machine found the client out of
      // attempts before it listened: "Connection refused" after 1.35 s,
      // once under ctest -j2, and every time with the front listening
      // after 600 ms instead of 150.
      client::ClientOptions patient = o;
      patient.reconnects = 1000;
      Front restarting(target, false, std::chrono::milliseconds(150));
      auto c = client::make_client(url(scheme, restarting.port()), patient);
      auto r = c->control(api::ControlQuery{});
      ASSERT_TRUE(r) << c->url() << ": " << r.error().message;
    }
    {
      client::ClientOptions once = o;
      once.timeout_s = 0.5;
      once.resend_after_s = 0.0;  // wait for the whole deadline on one connection
      Front hung(target, true, std::chrono::milliseconds(0));
      auto c = client::make_client(url(scheme, hung.port()), once);
      auto r = c->control(api::ControlQuery{});
      ASSERT_FALSE(r);
      EXPECT_NE(r.error().message.find("no answer within"), std::string::npos) << r.error().message;
    }
  }
}

TEST(Client, BadOptionsAreRefusedInOneLine) {
  client::ClientOptions o;
  EXPECT_TRUE(o.is_valid());
  o.resend_after_s = -1;
  ASSERT_FALSE(o.is_valid());
  EXPECT_NE(o.is_valid().error().message.find("resend"), std::string::npos);
  o = {};
  o.timeout_s = std::nan("");
  ASSERT_FALSE(o.is_valid());
  EXPECT_NE(o.is_valid().error().message.find("timeout"), std::string::npos);
  o = {};
  o.reconnects = -1;
  EXPECT_FALSE(o.is_valid());
}

// A lying server: well-formed JSON with a field of the wrong type, a
// non-finite number, an out-of-range region, or an error body whose message
// is not a string. Each is an error (the vehicle falls back on it); none may
// throw out of the client (a type_error once aborted `sim --fallback`).
TEST(Client, LyingServersAreErrorsNotCrashes) {
  client::ClientOptions o;
  o.timeout_s = 1.0;
  const std::string good_u = R"("u":{"thrust":9.8,"roll":0.0,"pitch":0.0},"cost":1.0)";
  const std::vector<std::pair<int, std::string>> lies = {
      {200, R"({"region":1,"v":[0,0,0],)" + good_u + R"(,"fallback":"no"})"},
      {200, R"({"region":1,"v":[0,0,1e999],)" + good_u + "}"},
      {200, R"({"region":99999999999,"v":[0,0,0],)" + good_u + "}"},
      // 2^64 - 1 was read as -1 and taken (exit 0; issue 29).
      {200, R"({"region":18446744073709551615,"v":[0,0,0],)" + good_u + "}"},
      {200, R"({"region":-1,"v":[0,0,0],)" + good_u + "}"},
      {200, R"({"region":1,"v":[0,0,0],)" + good_u + R"(,"sequence":[[0,0,0],"x"]})"},
      {400, R"({"error":{"code":"bad_request","message":7}})"},
      {500, R"({"error":"oops"})"},
  };
  for (const auto& [status, body] : lies) {
    FakeServer liar([status = status, body = body](int fd) {
      char b[4096];
      ::recv(fd, b, sizeof b, 0);
      const std::string answer =
          "HTTP/1.1 " + std::to_string(status) +
          " X\r\nContent-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
          "\r\nConnection: close\r\n\r\n" + body;
      ::send(fd, answer.data(), answer.size(), MSG_NOSIGNAL);
    });
    auto c = client::make_client(url(ServerUrl::Scheme::kHttp, liar.port()), o);
    index::Result<client::Reply> r = index::make_error(index::ErrorCode::kIo, "not asked");
    EXPECT_NO_THROW(r = c->control(api::ControlQuery{})) << body;
    EXPECT_FALSE(r) << body;
  }
}

// A TCP server's behaviour: read one request frame, answer it with frame
// (its id set to the request's).
std::function<void(int)> answers_with(const api::ResponseFrame& frame) {
  return [frame](int fd) {
    std::uint8_t in[api::kRequestBytes];
    if (::recv(fd, in, sizeof in, MSG_WAITALL) != static_cast<ssize_t>(sizeof in)) return;
    api::ResponseFrame f = frame;
    f.id = api::decode_request(in).id;
    const auto out = api::encode(f);
    ::send(fd, out.data(), out.size(), MSG_NOSIGNAL);
  };
}

// A lying TCP server: a well-framed status-0 answer whose numbers are NaN,
// Inf or absurd, or whose region is none. Each is an error; the frames once
// reached the vehicle as controls (sim flew 20 steps on NaN). With the
// vehicle's model the remote source also refuses what does not fit it.
TEST(Client, LyingTcpServersAreErrors) {
  client::ClientOptions o;
  o.timeout_s = 1.0;
  o.reconnects = 0;
  // An honest answer at psi = 0 (u = phi_psi(v)), then one field made a lie.
  const index::Model model = testing::paper_problem().model;
  const index::Attitude honest_u = index::applied_input(index::InputVector(0.1, 0, 0), 0.0, model);
  auto frame = [&](auto&& edit) {
    api::ResponseFrame f;
    f.status = api::FrameStatus::kOk;
    f.region = 3;
    f.v = index::InputVector(0.1, 0.0, 0.0);
    f.thrust = honest_u.thrust;
    f.roll = honest_u.roll;
    f.pitch = honest_u.pitch;
    f.cost = 1.0;
    edit(f);
    return f;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<api::ResponseFrame> lies = {
      frame([&](api::ResponseFrame& f) { f.v(0) = nan; }),
      frame([&](api::ResponseFrame& f) { f.thrust = INFINITY; }),
      frame([&](api::ResponseFrame& f) { f.roll = nan; }),
      frame([&](api::ResponseFrame& f) { f.cost = -INFINITY; }),
      frame([&](api::ResponseFrame& f) { f.region = -5; }),
  };
  for (const api::ResponseFrame& lie : lies) {
    FakeServer liar(answers_with(lie));
    auto c = client::make_client(url(ServerUrl::Scheme::kTcp, liar.port()), o);
    index::Result<client::Reply> r = index::make_error(index::ErrorCode::kIo, "not asked");
    EXPECT_NO_THROW(r = c->control(api::ControlQuery{}));
    ASSERT_FALSE(r) << "a lie was taken for an answer";
    EXPECT_EQ(r.error().code, index::ErrorCode::kCorrupt) << r.error().message;
  }
  // Finite but not a control of this vehicle: thrust beyond Tmax, a tilt
  // beyond eps_max, v of 1e308, or u that is not phi_psi(v).
  const std::vector<api::ResponseFrame> misfits = {
      frame([&](api::ResponseFrame& f) { f.thrust = -1.0; }),
      frame([&](api::ResponseFrame& f) { f.thrust = 2 * model.Tmax; }),
      frame([&](api::ResponseFrame& f) { f.pitch = 0.5; }),
      frame([&](api::ResponseFrame& f) { f.v(2) = 1e308; }),
      frame([&](api::ResponseFrame& f) { f.v(0) = 1.0; }),  // roll and pitch no longer follow
  };
  for (const api::ResponseFrame& lie : misfits) {
    FakeServer liar(answers_with(lie));
    auto c = client::make_client(url(ServerUrl::Scheme::kTcp, liar.port()), o);
    client::ControlSource src = client::remote_source(*c, LookupMode::kStrict, &model);
    double ns = 0;
    client::SourceAnswer a = src(index::StateVector::Zero(), 0.0, -1, &ns);
    ASSERT_FALSE(a) << "a misfit answer was flown: thrust " << lie.thrust << " pitch " << lie.pitch;
    EXPECT_EQ(a.error().code, index::ErrorCode::kCorrupt) << a.error().message;
  }
  // The honest frame itself is flown.
  FakeServer honest(answers_with(frame([](api::ResponseFrame&) {})));
  auto c = client::make_client(url(ServerUrl::Scheme::kTcp, honest.port()), o);
  client::ControlSource src = client::remote_source(*c, LookupMode::kStrict, &model);
  double ns = 0;
  client::SourceAnswer a = src(index::StateVector::Zero(), 0.0, -1, &ns);
  ASSERT_TRUE(a) << a.error().message;
  EXPECT_TRUE(a.value().has_value());
}

}  // namespace
}  // namespace flatmpc
