// The server end to end on loopback: every HTTP endpoint and code, bad input
// of every kind, the TCP protocol (pipelining, bad frames, cut-off clients,
// the connection limit), answers equal to the embedded facade, concurrent
// clients and reload under load. Servers bind 127.0.0.1 on free ports and
// stop with the test; every loop is bounded.
#include "flatmpc/server/server.hpp"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "flatmpc/api/tcp_frame.hpp"
#include "flatmpc/flatmpc.hpp"
#include "flatmpc/index/explicit_solution.hpp"
#include "flatmpc/partition/builder.hpp"
#include "log.hpp"  // server-internal: the warning budget
#include "server_fixture.hpp"

// After Eigen: <resolv.h>, which httplib pulls in, defines a macro _res.
#include <httplib.h>

namespace flatmpc {
namespace {

using nlohmann::json;

using testing::start_server;

httplib::Client client(const server::Server& s) {
  httplib::Client c("127.0.0.1", s.http_port());
  c.set_tcp_nodelay(true);
  c.set_read_timeout(10, 0);
  return c;
}

// A blocking loopback TCP connection with a receive timeout.
class TcpConn {
 public:
  explicit TcpConn(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    ok_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    const int one = 1;
    ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    timeval tv{10, 0};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~TcpConn() { ::close(fd_); }
  bool ok() const { return ok_; }
  int fd() const { return fd_; }
  bool send_bytes(const void* p, std::size_t n) {
    return ::send(fd_, p, n, MSG_NOSIGNAL) == static_cast<ssize_t>(n);
  }
  bool send_frame(const api::RequestFrame& f) {
    const auto b = api::encode(f);
    return send_bytes(b.data(), b.size());
  }
  // Reads exactly n bytes; false on close or timeout.
  bool recv_bytes(std::uint8_t* p, std::size_t n) {
    while (n > 0) {
      const ssize_t r = ::recv(fd_, p, n, 0);
      if (r <= 0) return false;
      p += r;
      n -= static_cast<std::size_t>(r);
    }
    return true;
  }
  std::optional<api::ResponseFrame> recv_frame() {
    std::uint8_t b[api::kResponseBytes];
    if (!recv_bytes(b, sizeof b)) return std::nullopt;
    return api::decode_response(b);
  }
  // Reads one HTTP response (headers, then Content-Length bytes of body);
  // false on close or timeout.
  bool recv_http_response() {
    std::string got;
    std::uint8_t c;
    while (got.find("\r\n\r\n") == std::string::npos) {
      if (!recv_bytes(&c, 1)) return false;
      got += static_cast<char>(c);
    }
    std::string lower = got;
    for (char& ch : lower) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    const auto at = lower.find("content-length: ");
    std::size_t body = at == std::string::npos ? 0 : std::stoul(got.substr(at + 16));
    for (; body > 0; --body) {
      if (!recv_bytes(&c, 1)) return false;
    }
    return true;
  }
  // True when the server closed the connection (EOF) within the timeout,
  // after sending nothing more (or, with any_answer, after anything).
  // True when the server has closed the connection by now (no waiting).
  bool closed_already() {
    std::uint8_t b;
    return ::recv(fd_, &b, 1, MSG_PEEK | MSG_DONTWAIT) == 0;
  }
  bool closed_by_peer(bool any_answer = false, std::string* answer = nullptr) {
    std::uint8_t b[4096];
    for (int i = 0; i < 1000; ++i) {
      const ssize_t r = ::recv(fd_, b, sizeof b, 0);
      if (r == 0) return true;
      if (r < 0 || !any_answer) return false;
      if (answer) answer->append(reinterpret_cast<char*>(b), static_cast<std::size_t>(r));
    }
    return false;
  }

 private:
  int fd_ = -1;
  bool ok_ = false;
};

api::RequestFrame frame(std::uint32_t id, const StateVector& x, double psi = 0.0) {
  api::RequestFrame f;
  f.id = id;
  f.x = x;
  f.psi = psi;
  return f;
}

std::string query_body(const StateVector& x, double psi = 0.0) {
  return json({{"x", {x(0), x(1), x(2), x(3), x(4), x(5)}}, {"psi", psi}}).dump();
}

const Controller& embedded() {
  static const Controller c = Controller::open(testing::store_with_horizon(2)).value();
  return c;
}

// The control endpoints: an answer, outside in strict and nearest mode,
// with a hint, and a batch mixing them.
TEST(Server, ControlAnswersOutsideHintAndBatch) {
  auto s = start_server();
  ASSERT_TRUE(s);
  auto c = client(*s);
  StateVector x;
  x << 0.5, -0.3, 0.2, 0, 0, 0;
  auto r = c.Post("/v1/control", query_body(x, 0.2), "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/json");
  const json ok = json::parse(r->body);
  Control want;
  ASSERT_EQ(embedded().evaluate(x, 0.2, &want), EvalStatus::kOk);
  EXPECT_EQ(ok["region"], want.region);
  EXPECT_NEAR(ok["u"]["thrust"].get<double>(), want.u.thrust, 1e-12);
  EXPECT_EQ(ok["sequence"].size(), 2u);
  EXPECT_EQ(ok["fallback"], false);

  StateVector far;
  far << 1.5, 1.5, 1.5, 1, 1, 1;
  r = c.Post("/v1/control", query_body(far), "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 422);
  EXPECT_EQ(json::parse(r->body)["error"]["code"], "outside_feasible_set");
  r = c.Post("/v1/control", R"({"x":[1.5,1.5,1.5,1,1,1],"mode":"nearest"})", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(json::parse(r->body)["fallback"], true);

  // With a hint (the walk) the answer is the same.
  r = c.Post("/v1/control",
             json({{"x", {0.5, -0.3, 0.2, 0, 0, 0}}, {"psi", 0.2}, {"hint", 3}}).dump(),
             "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(json::parse(r->body)["region"], want.region);

  r = c.Post("/v1/control/batch",
             R"({"queries":[{"x":[0,0,0,0,0,0]},{"x":[1]},{"x":[1.5,1.5,1.5,1,1,1]}]})",
             "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  const json batch = json::parse(r->body)["results"];
  ASSERT_EQ(batch.size(), 3u);
  EXPECT_EQ(batch[0]["u"]["thrust"], 9.81);
  EXPECT_EQ(batch[1]["error"]["code"], "bad_request");
  EXPECT_EQ(batch[2]["error"]["code"], "outside_feasible_set");
}

// The read-only endpoints: the store's description, a region, 404s, health
// and the metrics.
// A store of kind mpqp (SPEC section 13): POST /v1/solve and /v1/solve/batch
// answer z*(theta) as ExplicitSolution::solve does; the quadcopter's
// endpoints refuse it in one line, /v1/store describes it; on the
// quadcopter's store /v1/solve takes theta as x.
TEST(Server, SolvesAnMpqpStoreAndTheQuadcoptersByTheta) {
  const std::string path = ::testing::TempDir() + "/server_factory.fmpc";
  {
    index::GeneralProblem g;
    g.kind = index::ProblemKind::kMpqp;
    index::MpqpProblem& p = g.mpqp;
    p.H = Eigen::Vector4d(306, 324, 324, 252).asDiagonal();
    p.f = Eigen::VectorXd::Constant(4, 25.0);
    p.F = Eigen::MatrixXd::Zero(4, 2);
    p.A.resize(8, 4);
    p.A << 1, 1, 0, 0, 0, 0, 1, 1, -1, 0, -1, 0, 0, -1, 0, -1, -Eigen::MatrixXd::Identity(4, 4);
    p.b = Eigen::VectorXd::Zero(8);
    p.b(0) = 350;
    p.b(1) = 600;
    p.B = Eigen::MatrixXd::Zero(8, 2);
    p.B(2, 0) = -1;
    p.B(3, 1) = -1;
    p.thmin = Eigen::VectorXd::Zero(2);
    p.thmax = Eigen::VectorXd::Constant(2, 1000.0);
    p.Ath.resize(0, 2);
    partition::ExplorerOptions eo;
    eo.threads = 2;
    auto written = partition::build_store(g, path, eo, {}, false, "");
    ASSERT_TRUE(written) << written.error().message;
  }
  auto solution = index::ExplicitSolution::load(path);
  ASSERT_TRUE(solution) << solution.error().message;
  server::ServerOptions o;
  o.store_path = path;
  auto s = start_server(o);
  ASSERT_TRUE(s);
  auto c = client(*s);
  auto r = c.Post("/v1/solve", R"({"theta": [300, 500]})", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
  index::SolutionAnswer want;
  ASSERT_EQ(solution.value().solve(index::ParamVector(Eigen::Vector2d(300, 500)), &want),
            EvalStatus::kOk);
  const json ok = json::parse(r->body);
  EXPECT_EQ(ok["region"].get<int>(), want.region);
  ASSERT_EQ(ok["z"].size(), 4u);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(ok["z"][i].get<double>(), want.z(i));
  EXPECT_EQ(ok["cost"].get<double>(), want.cost);
  r = c.Post("/v1/solve", R"({"theta": [900, 900]})", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 422);
  EXPECT_EQ(json::parse(r->body)["error"]["code"], "outside_feasible_set");
  r = c.Post("/v1/solve", R"({"theta": [1, 2, 3]})", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  r = c.Post("/v1/solve/batch",
             R"({"queries": [{"theta": [300, 500]}, {"theta": [900, 900]}, {}]})",
             "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const json batch = json::parse(r->body)["results"];
  ASSERT_EQ(batch.size(), 3u);
  EXPECT_EQ(batch[0], ok);
  EXPECT_EQ(batch[1]["error"]["code"], "outside_feasible_set");
  EXPECT_EQ(batch[2]["error"]["code"], "bad_request");
  r = c.Post("/v1/control", R"({"x": [0, 0, 0, 0, 0, 0]})", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  EXPECT_NE(r->body.find("POST /v1/solve"), std::string::npos) << r->body;
  r = c.Get("/v1/store");
  ASSERT_TRUE(r);
  EXPECT_EQ(json::parse(r->body)["kind"], "mpqp");
  EXPECT_EQ(json::parse(r->body)["regions"], 4);
  s.reset();

  auto q = start_server();  // the quadcopter's store: theta is x
  ASSERT_TRUE(q);
  auto qc = client(*q);
  r = qc.Post("/v1/solve", R"({"theta": [0.5, -0.3, 0.2, 0, 0, 0]})", "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  StateVector x;
  x << 0.5, -0.3, 0.2, 0, 0, 0;
  Control control;
  ASSERT_EQ(embedded().evaluate(x, 0.0, &control), EvalStatus::kOk);
  EXPECT_EQ(json::parse(r->body)["region"], control.region);
  EXPECT_NEAR(json::parse(r->body)["u"]["thrust"].get<double>(), control.u.thrust, 1e-12);
}

TEST(Server, StoreRegionHealthAndMetricsEndpoints) {
  auto s = start_server();
  ASSERT_TRUE(s);
  auto c = client(*s);
  // One answered and one refused query, for the metrics below.
  ASSERT_TRUE(c.Post("/v1/control", R"({"x":[0.5,-0.3,0.2,0,0,0]})", "application/json"));
  ASSERT_TRUE(c.Post("/v1/control", R"({"x":[1.5,1.5,1.5,1,1,1]})", "application/json"));
  auto r = c.Get("/v1/store");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  const json store = json::parse(r->body);
  // The store's own count, not a number one build once gave.
  const int regions = embedded().mpc().num_regions();
  EXPECT_EQ(store["regions"], regions);
  EXPECT_EQ(store["problem"]["Np"], 2);

  r = c.Get("/v1/regions/7");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  const json region = json::parse(r->body);
  EXPECT_EQ(region["H"].size(), embedded().mpc().regions()[7].H.rows());
  EXPECT_TRUE(region.contains("F") && region.contains("mu") && region.contains("neighbors"));
  const std::string past_the_end = "/v1/regions/" + std::to_string(regions);
  for (const std::string& bad :
       {past_the_end, std::string("/v1/regions/-1"), std::string("/v1/regions/abc"),
        std::string("/v1/regions/99999999999999999999"), std::string("/nope"),
        std::string("/v1/control")}) {
    r = c.Get(bad);
    ASSERT_TRUE(r) << bad;
    EXPECT_EQ(r->status, 404) << bad;
    EXPECT_EQ(json::parse(r->body)["error"]["code"], "not_found") << bad;
  }

  r = c.Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->body, R"({"status":"ok"})");
  r = c.Get("/metrics");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  const std::string regions_line = "flatmpc_store_regions " + std::to_string(regions);
  for (const std::string& want_line :
       {std::string("flatmpc_http_requests_total{endpoint=\"/v1/control\",status=\"200\"}"),
        std::string("flatmpc_http_requests_total{endpoint=\"/v1/control\",status=\"422\"}"),
        std::string(
            "flatmpc_http_request_duration_seconds_bucket{endpoint=\"/v1/control\",le=\"+Inf\"}"),
        std::string("flatmpc_lookup_duration_seconds_count"), regions_line,
        std::string("flatmpc_store_info{checksum=\"")}) {
    EXPECT_NE(r->body.find(want_line), std::string::npos) << want_line;
  }
}

// A 64 KiB body limit, a 1 s read timeout and a 2 s idle timeout: the bad
// input tests meet each limit in well under a second.
server::ServerOptions tight_http_limits() {
  server::ServerOptions o;
  o.max_body_bytes = 64 * 1024;
  o.read_timeout_s = 1;
  o.idle_timeout_s = 2;
  return o;
}

// Malformed bodies get 400 bad_request, and serving goes on.
TEST(Server, BadHttpBodiesGetAnError) {
  auto s = start_server(tight_http_limits());
  ASSERT_TRUE(s);
  auto c = client(*s);
  const std::vector<std::string> bodies = {
      "",
      "{",
      "not json",
      "[]",
      R"({"x":[1,2,3]})",
      R"({"x":[1,2,3,4,5,6,7]})",
      R"({"x":"abc"})",
      R"({"x":[1,2,3,4,5,null]})",
      R"({"x":[1e999,0,0,0,0,0]})",
      R"({"x":[NaN,0,0,0,0,0]})",
      R"({"x":[0,0,0,0,0,0],"psi":"north"})",
      R"({"x":[0,0,0,0,0,0],"mode":"loose"})",
      R"({"x":[0,0,0,0,0,0],"hint":1.5})",
      std::string("\xff\xfe{\"x\":[0,0,0,0,0,0]}"),
      std::string("{\"x\":[0,0,0,0,0,0]}\0junk", 24),  // nlohmann stopped at the NUL
      // Nested past any query (issue 29: 4 MB of '[' once took a thread
      // for 0.9 s): refused before parsing; brackets inside strings count not.
      std::string(60000, '['),
      R"({"x":[0,0,0,0,0,0],"vehicle":[[[[[[[[[]]]]]]]]]})",
  };
  for (const std::string& b : bodies) {
    auto r = c.Post("/v1/control", b, "application/json");
    ASSERT_TRUE(r) << b;
    EXPECT_EQ(r->status, 400) << b;
    EXPECT_EQ(json::parse(r->body)["error"]["code"], "bad_request") << b;
  }
  {
    auto r = c.Post("/v1/control", std::string(60000, '['), "application/json");
    ASSERT_TRUE(r);
    EXPECT_NE(r->body.find("nested deeper than 8"), std::string::npos) << r->body;
    // Brackets inside a string are no nesting.
    r = c.Post("/v1/control", R"({"x":[0.1,0,0,0,0,0],"vehicle":"[[[[[[[[[[[["})",
               "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200) << r->body;
  }

  for (const std::string& b : {std::string("{"), std::string(R"({"queries":3})")}) {
    auto r = c.Post("/v1/control/batch", b, "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400) << b;
  }
}

// Oversized bodies and batches get 413; a half-sent request 400 at its read
// timeout; garbage 400; serving goes on.
TEST(Server, OversizedSlowAndGarbageHttpInput) {
  auto s = start_server(tight_http_limits());
  ASSERT_TRUE(s);
  auto c = client(*s);
  // Oversized: one body over the limit, one batch over 10,000 queries.
  auto r = c.Post("/v1/control", std::string(70 * 1024, ' '), "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 413);
  EXPECT_EQ(json::parse(r->body)["error"]["code"], "payload_too_large");
  {
    server::ServerOptions big;
    auto s2 = start_server(big);
    auto c2 = client(*s2);
    std::string many = R"({"queries":[)";
    for (int i = 0; i < 10001; ++i) many += std::string(i ? "," : "") + R"({"x":[0,0,0,0,0,0]})";
    many += "]}";
    r = c2.Post("/v1/control/batch", many, "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 413);
  }
  // A half-sent request is answered 400 after the read timeout and the
  // connection closed by the idle timeout at the latest; others are served
  // meanwhile.
  TcpConn slow(s->http_port());
  ASSERT_TRUE(slow.ok());
  const std::string partial =
      "POST /v1/control HTTP/1.1\r\nHost: x\r\nContent-Length: 100\r\n\r\n{";
  ASSERT_TRUE(slow.send_bytes(partial.data(), partial.size()));
  r = c.Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  std::string answer;
  EXPECT_TRUE(slow.closed_by_peer(true, &answer));
  if (!answer.empty()) {
    EXPECT_EQ(answer.substr(0, 12), "HTTP/1.1 400") << answer;
  }
  // Garbage instead of HTTP.
  TcpConn junk(s->http_port());
  const std::string garbage = "\x01\x02 nonsense\r\n\r\n";
  junk.send_bytes(garbage.data(), garbage.size());
  std::uint8_t buf[512];
  junk.recv_bytes(buf, 12);
  EXPECT_EQ(std::string(reinterpret_cast<char*>(buf), 12), "HTTP/1.1 400");
  r = c.Post("/v1/control", R"({"x":[0,0,0,0,0,0]})", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

// Requests that mean one thing here and another to a front, a log or a
// proxy are refused, as nginx refuses them (issue 29, item 7): a key twice
// in one JSON object (the last won), a folded header line, HTTP/1.1
// without Host, a repeated Content-Length. HTTP/1.0 needs no Host.
TEST(Server, AmbiguousRequestsAreRefused) {
  auto s = start_server();
  ASSERT_TRUE(s);
  auto c = client(*s);
  for (const auto& [body, key] : std::vector<std::pair<std::string, std::string>>{
           {R"({"x":[0,0,0,0,0,0],"x":[9,9,9,9,9,9]})", "x"},
           {R"({"x":[0,0,0,0,0,0],"mode":"bogus","mode":"strict"})", "mode"},
           {R"({"queries":[{"x":[0,0,0,0,0,0],"psi":0,"psi":1}]})", "psi"}}) {
    auto r = c.Post(body.find("queries") != std::string::npos ? "/v1/control/batch" : "/v1/control",
                    body, "application/json");
    ASSERT_TRUE(r) << body;
    EXPECT_EQ(r->status, 400) << body;
    EXPECT_NE(r->body.find("\"" + key + "\\\" appears twice"), std::string::npos) << r->body;
  }
  const std::string q = R"({"x":[0,0,0,0,0,0]})";
  const std::string length = "Content-Length: " + std::to_string(q.size()) + "\r\n";
  for (const auto& [head, status] : std::vector<std::pair<std::string, std::string>>{
           {"POST /v1/control HTTP/1.1\r\nHost: x\r\nX-A: a\r\n b\r\n" + length, "400"},
           {"POST /v1/control HTTP/1.1\r\n" + length, "400"},
           {"POST /v1/control HTTP/1.1\r\nHost: x\r\n" + length + length, "400"},
           {"POST /v1/control HTTP/1.0\r\n" + length, "200"},
           {"POST /v1/control HTTP/1.1\r\nHost: x\r\n" + length, "200"}}) {
    TcpConn conn(s->http_port());
    const std::string request = head + "Connection: close\r\n\r\n" + q;
    ASSERT_TRUE(conn.send_bytes(request.data(), request.size()));
    std::string answer;
    conn.closed_by_peer(true, &answer);
    EXPECT_EQ(answer.substr(9, 3), status) << head << answer;
  }
}

// A body over the limit with an honest Content-Length, written whole before
// the answer is read (as Python's http.client does): the server answers
// 413 and reads on, discarding, until the client is done, so the client
// gets the 413 and not a reset (issue 29, item 5: BrokenPipeError 20 times
// in 20 when the server closed after 1 MB).
TEST(Server, ABodyOverTheLimitWrittenWholeGets413NotAReset) {
  server::ServerOptions o;
  o.max_body_bytes = 64 * 1024;
  auto s = start_server(o);
  ASSERT_TRUE(s);
  const std::string body(8u << 20, ' ');
  const std::string head =
      "POST /v1/control HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
      "Content-Length: " +
      std::to_string(body.size()) + "\r\n\r\n";
  TcpConn conn(s->http_port());
  ASSERT_TRUE(conn.send_bytes(head.data(), head.size()));
  ASSERT_TRUE(conn.send_bytes(body.data(), body.size())) << "the server reset the connection";
  std::string answer;
  conn.closed_by_peer(true, &answer);
  EXPECT_EQ(answer.substr(0, 12), "HTTP/1.1 413") << answer.substr(0, 200);
}

// Bodies whose size the body limit does not bound are refused before a byte
// of them is read: chunked (411), compressed (415), no length (411), and a
// declared length above the limit (413, at once, not after reading it). A
// Range header is ignored: it used to cut any answer into byte ranges.
TEST(Server, RefusesUnboundedBodiesAndIgnoresRanges) {
  server::ServerOptions o;
  o.max_body_bytes = 64 * 1024;
  auto s = start_server(o);
  ASSERT_TRUE(s);
  // The status line of the answer to one raw request.
  auto raw = [&](const std::string& request) {
    TcpConn conn(s->http_port());
    EXPECT_TRUE(conn.ok());
    EXPECT_TRUE(conn.send_bytes(request.data(), request.size()));
    std::uint8_t status[12];
    if (!conn.recv_bytes(status, sizeof status)) return std::string("(closed)");
    return std::string(reinterpret_cast<char*>(status), sizeof status);
  };
  const std::string body = R"({"x":[0,0,0,0,0,0]})";
  const std::string chunked =
      raw("POST /v1/control HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n" +
          std::string("14\r\n") + body + "\r\n0\r\n\r\n");
  EXPECT_EQ(chunked, "HTTP/1.1 411");
  const std::string gzip =
      raw("POST /v1/control HTTP/1.1\r\nHost: x\r\nContent-Encoding: gzip\r\nContent-Length: "
          "4\r\n\r\nabcd");
  EXPECT_EQ(gzip, "HTTP/1.1 415");
  const std::string lengthless = raw("POST /v1/control HTTP/1.1\r\nHost: x\r\n\r\n" + body);
  EXPECT_EQ(lengthless, "HTTP/1.1 411");
  // 1 GB announced, 20 bytes sent: refused without waiting for the rest.
  const auto t0 = std::chrono::steady_clock::now();
  const std::string huge =
      raw("POST /v1/control HTTP/1.1\r\nHost: x\r\nContent-Length: 1000000000\r\n\r\n" + body);
  EXPECT_EQ(huge, "HTTP/1.1 413");
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(3));
  auto c = client(*s);
  auto r = c.Get("/healthz", {{"Range", "bytes=0-3,5-6"}});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(json::parse(r->body)["status"], "ok");
  r = c.Post("/v1/control", body, "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

// Hostile HTTP peers (issue 17; docs/hardening.md). Idle keep-alive
// connections hold no thread: 300 of them (and slowloris peers) leave a
// fresh client served. The answer below must come long before the idle
// timeout (30 s) that used to free a worker; the client's own timeout is 5 s.
TEST(Server, IdleAndSlowlorisConnectionsDoNotStarveNewClients) {
  server::ServerOptions o;
  o.read_timeout_s = 1;  // a request must be whole 1 s after its first byte
  auto s = start_server(o);
  ASSERT_TRUE(s);
  std::vector<std::unique_ptr<TcpConn>> idle;
  for (int i = 0; i < 300; ++i) {
    idle.push_back(std::make_unique<TcpConn>(s->http_port()));
    ASSERT_TRUE(idle.back()->ok()) << i;
  }
  std::vector<std::unique_ptr<TcpConn>> slow;
  const std::string start = "POST /v1/control HTTP/1.1\r\nHost: x\r\nContent-Le";
  for (int i = 0; i < 40; ++i) {
    slow.push_back(std::make_unique<TcpConn>(s->http_port()));
    ASSERT_TRUE(slow.back()->send_bytes(start.data(), start.size()));
  }
  httplib::Client c("127.0.0.1", s->http_port());
  c.set_tcp_nodelay(true);
  c.set_connection_timeout(5, 0);
  c.set_read_timeout(5, 0);
  auto r = c.Post("/v1/control", R"({"x":[0,0,0,0,0,0]})", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  // The slowloris peers keep dribbling; each is cut off at its deadline
  // whatever its pace (a byte every 300 ms would have lasted for ever).
  for (int k = 0; k < 3; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    for (auto& conn : slow) conn->send_bytes("n", 1);
  }
  int closed = 0;
  for (auto& conn : slow) closed += conn->closed_by_peer(true);
  EXPECT_EQ(closed, 40);
  r = c.Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

// At the connection cap the longest idle connection makes room for a new
// client; pipelined requests are all answered, in order; a header section
// over the limit gets 431 and the connection closed.
TEST(Server, ConnectionCapPipeliningAndHeaderFlood) {
  server::ServerOptions o;
  o.max_http_connections = 16;
  auto s = start_server(o);
  ASSERT_TRUE(s);
  // Each of the 16 answered once (so the server holds it, not a guessed
  // time after connecting), then idle, the first the longest.
  std::vector<std::unique_ptr<TcpConn>> idle;
  const std::string health = "GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n";
  for (int i = 0; i < 16; ++i) {
    idle.push_back(std::make_unique<TcpConn>(s->http_port()));
    ASSERT_TRUE(idle.back()->send_bytes(health.data(), health.size()));
    ASSERT_TRUE(idle.back()->recv_http_response()) << "connection " << i;
  }
  auto c = client(*s);
  auto r = c.Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_TRUE(idle.front()->closed_by_peer());  // the oldest made room
  idle.clear();

  // A burst of new connections, each beyond the cap: each evicts one idle
  // connection of its own. (Accepted faster than the evicted ones closed,
  // they used to choose the same longest-idle connection again and again,
  // so the sessions outgrew the cap; under issue 29's attack soak they took
  // every descriptor and the server accepted nothing for 5 s.)
  std::vector<std::unique_ptr<TcpConn>> burst;
  for (int i = 0; i < 200; ++i) {
    burst.push_back(std::make_unique<TcpConn>(s->http_port()));
    ASSERT_TRUE(burst.back()->ok()) << i;
  }
  // On a new connection, accepted after the whole burst (c's own idle
  // connection may have made room for one of it).
  auto after = client(*s);
  r = after.Get("/healthz");
  ASSERT_TRUE(r) << httplib::to_string(r.error());
  EXPECT_EQ(r->status, 200);
  int still_open = 0;
  for (int wait = 0; wait < 250; ++wait) {  // at most 5 s for the closes to land
    still_open = 0;
    for (auto& conn : burst) still_open += !conn->closed_already();
    if (still_open <= 16) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  // (Which ones stay is the server's choice: the longest idle by its own
  // clock, counted from their accept, go first.)
  EXPECT_LE(still_open, 16);
  burst.clear();

  TcpConn pipe(s->http_port());
  std::string ten;
  for (int i = 0; i < 10; ++i) {
    const std::string body = "{\"x\":[0,0,0,0,0," + std::to_string(i * 0.01) + "]}";
    ten +=
        "POST /v1/control HTTP/1.1\r\nHost: x\r\nContent-Length: " + std::to_string(body.size()) +
        "\r\n\r\n" + body;
  }
  ten += "GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n";
  ASSERT_TRUE(pipe.send_bytes(ten.data(), ten.size()));
  std::string answers;
  EXPECT_TRUE(pipe.closed_by_peer(true, &answers));
  int oks = 0;
  for (std::size_t at = 0; (at = answers.find("HTTP/1.1 200", at)) != std::string::npos; ++at)
    ++oks;
  EXPECT_EQ(oks, 11) << answers.substr(0, 400);
  EXPECT_NE(answers.rfind(R"({"status":"ok"})"), std::string::npos);
  // In order: the answers' vz inputs follow the queries' vz.
  double last = -1;
  for (int i = 0; i < 10; ++i) {
    Control want;
    StateVector x;
    x << 0, 0, 0, 0, 0, i * 0.01;
    ASSERT_EQ(embedded().evaluate(x, 0.0, &want), EvalStatus::kOk);
    char v3[64];
    std::snprintf(v3, sizeof v3, "%.17g", want.v(2));
    const auto at = answers.find(json(want.v(2)).dump());
    ASSERT_NE(at, std::string::npos) << i << " " << v3;
    EXPECT_GT(static_cast<double>(at), last);
    last = static_cast<double>(at);
  }

  TcpConn flood(s->http_port());
  std::string head = "GET /healthz HTTP/1.1\r\nHost: x\r\n";
  for (int i = 0; i < 2000; ++i) head += "X-Flood-" + std::to_string(i) + ": y\r\n";
  head += "\r\n";
  flood.send_bytes(head.data(), head.size());
  std::string answer;
  EXPECT_TRUE(flood.closed_by_peer(true, &answer));
  EXPECT_EQ(answer.substr(0, 12), "HTTP/1.1 431") << answer.substr(0, 200);
  r = after.Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

// The ground-station endpoints (issue 19). The vehicle table: from TCP
// connections and named HTTP queries, bounded against a flood of names.
TEST(Server, VehiclesFromTcpAndNamedHttpQueriesBounded) {
  auto s = start_server();
  ASSERT_TRUE(s);
  auto c = client(*s);
  StateVector x;
  x << 0.4, -0.2, 0.1, 0.05, 0, 0;
  TcpConn vehicle(s->tcp_port());
  ASSERT_TRUE(vehicle.send_frame(frame(1, x)));
  ASSERT_TRUE(vehicle.recv_frame());
  auto r =
      c.Post("/v1/control", R"({"x":[0.1,0,0,0,0,0],"vehicle":"ground-1"})", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  for (const char* bad :
       {R"({"x":[0,0,0,0,0,0],"vehicle":3})", R"({"x":[0,0,0,0,0,0],"vehicle":""})",
        R"({"x":[0,0,0,0,0,0],"vehicle":"a\nb"})"}) {
    r = c.Post("/v1/control", bad, "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400) << bad;
  }
  r = c.Get("/v1/vehicles");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  json v = json::parse(r->body)["vehicles"];
  ASSERT_EQ(v.size(), 2u) << r->body;
  Control want;
  ASSERT_EQ(embedded().evaluate(x, 0.0, &want), EvalStatus::kOk);
  bool tcp_seen = false, http_seen = false;
  for (const json& e : v) {
    if (e["id"].get<std::string>().rfind("tcp 127.0.0.1:", 0) == 0) {
      tcp_seen = true;
      EXPECT_EQ(e["region"], want.region);
      EXPECT_NEAR(e["x"][0].get<double>(), 0.4, 1e-12);
      EXPECT_NEAR(e["u"]["thrust"].get<double>(), want.u.thrust, 1e-12);
      EXPECT_GE(e["age_s"].get<double>(), 0.0);
    }
    http_seen |= e["id"] == "ground-1";
  }
  EXPECT_TRUE(tcp_seen && http_seen) << r->body;
  // A flood of names: the table stays bounded.
  for (int i = 0; i < 600; ++i) {
    c.Post("/v1/control",
           json({{"x", {0, 0, 0, 0, 0, 0}}, {"vehicle", "v" + std::to_string(i)}}).dump(),
           "application/json");
  }
  r = c.Get("/v1/vehicles");
  ASSERT_TRUE(r);
  EXPECT_LE(json::parse(r->body)["vehicles"].size(), 256u);
}

// /v1/slice against eval at sampled pixels; its refusals name the field.
TEST(Server, SliceAgreesWithEvalAndNamesWhatItRefuses) {
  auto s = start_server();
  ASSERT_TRUE(s);
  auto c = client(*s);
  // The slice: entry r*N + c is the state with axis I at lo + (c + 0.5) step.
  auto r = c.Get("/v1/slice?axes=0,3&at=0,0.1,0,0,0.2,0&lo=-1.5,-1&hi=1.5,1&res=40");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const json sl = json::parse(r->body);
  ASSERT_EQ(sl["res"], 40);
  ASSERT_EQ(sl["regions"].size(), 1600u);
  std::mt19937_64 rng(4);
  int inside = 0, outside = 0;
  for (int k = 0; k < 200; ++k) {
    const int row = static_cast<int>(rng() % 40), col = static_cast<int>(rng() % 40);
    StateVector p;
    p << -1.5 + (col + 0.5) * 3.0 / 40, 0.1, 0, -1 + (row + 0.5) * 2.0 / 40, 0.2, 0;
    Control e;
    const bool ok = embedded().evaluate(p, 0.0, &e) == EvalStatus::kOk;
    const int got = sl["regions"][row * 40 + col];
    if (!ok) {
      EXPECT_EQ(got, -1) << row << "," << col;
      ++outside;
      continue;
    }
    ++inside;
    // The same region, or on a shared facet another one holding the state.
    if (got != e.region) {
      ASSERT_GE(got, 0);
      EXPECT_LE(embedded().mpc().regions()[got].violation(p), index::kBoundaryTolerance);
    }
  }
  EXPECT_GT(inside, 50);
  EXPECT_GT(outside, 0);
  for (const auto& [query, field] :
       std::vector<std::pair<std::string, std::string>>{{"", "axes"},
                                                        {"?axes=0,0", "axes"},
                                                        {"?axes=0,9", "axes"},
                                                        {"?axes=0,1&at=1,2", "at"},
                                                        {"?axes=0,1&lo=1,1&hi=0,0", "lo"},
                                                        {"?axes=0,1&res=401", "res"},
                                                        {"?axes=0,1&res=2.5", "res"},
                                                        {"?axes=0,1&bogus=1", "bogus"}}) {
    r = c.Get("/v1/slice" + query);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400) << query;
    EXPECT_NE(json::parse(r->body)["error"]["message"].get<std::string>().find(field),
              std::string::npos)
        << query << ": " << r->body;
  }
}

// The page at GET / and its script, with no inline script and nothing
// from elsewhere; none with ui off.
TEST(Server, ThePageAndItsScriptAndNoneWithUiOff) {
  auto s = start_server();
  ASSERT_TRUE(s);
  auto c = client(*s);
  auto r = c.Get("/");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "text/html; charset=utf-8");
  EXPECT_NE(r->body.find("<script src=\"/ui.js\">"), std::string::npos);
  EXPECT_EQ(r->body.find("<script>"), std::string::npos);  // no inline script
  EXPECT_EQ(r->body.find("http://"), std::string::npos);   // nothing fetched from elsewhere
  EXPECT_EQ(r->body.find("https://"), std::string::npos);
  EXPECT_NE(r->get_header_value("Content-Security-Policy").find("script-src 'self'"),
            std::string::npos);
  r = c.Get("/ui.js");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "text/javascript; charset=utf-8");
  EXPECT_NE(r->body.find("/v1/vehicles"), std::string::npos);
  EXPECT_EQ(r->body.find("innerHTML"), std::string::npos);  // names are text, never markup
  EXPECT_EQ(r->body.find("http://"), std::string::npos);
  EXPECT_EQ(r->body.find("https://"), std::string::npos);

  server::ServerOptions no_ui;
  no_ui.ui = false;
  auto quiet = start_server(no_ui);
  ASSERT_TRUE(quiet);
  r = client(*quiet).Get("/");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 404);
}

// A TCP peer that sends frames but never reads its answers is closed once
// an answer has waited the read timeout (1 s here) for room in its socket.
TEST(Server, ATcpPeerThatStopsReadingIsClosedAtTheWriteTimeout) {
  server::ServerOptions o;
  o.read_timeout_s = 1;
  o.idle_timeout_s = 30;
  auto s = start_server(o);
  ASSERT_TRUE(s);
  TcpConn greedy(s->tcp_port());
  ASSERT_TRUE(greedy.ok());
  const auto bytes = api::encode(frame(1, StateVector::Zero()));
  std::string burst;
  for (int i = 0; i < 1024; ++i)
    burst.append(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  // Sends until the connection breaks (the server closed it), never reading:
  // bounded by 60 s (the idle timeout is 30 s: closing sooner is the write
  // timeout at work).
  const auto t0 = std::chrono::steady_clock::now();
  bool broken = false;
  while (!broken && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60)) {
    const ssize_t n = ::send(greedy.fd(), burst.data(), burst.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) broken = true;
    if (n < 0) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(broken);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(25));
  // Others are served.
  TcpConn other(s->tcp_port());
  ASSERT_TRUE(other.send_frame(frame(7, StateVector::Zero())));
  const auto reply = other.recv_frame();
  ASSERT_TRUE(reply);
  EXPECT_EQ(reply->id, 7u);
}

// A TCP peer dribbling a byte at a time must finish its frame within the
// read timeout of the frame's first byte (the idle timer used to restart on
// any byte, so 256 such peers locked every vehicle out); whole frames at any
// pace are served.
TEST(Server, ADribblingTcpPeerIsDroppedAtItsFrameDeadline) {
  server::ServerOptions o;
  o.read_timeout_s = 1;
  o.idle_timeout_s = 30;
  auto s = start_server(o);
  ASSERT_TRUE(s);
  TcpConn slow(s->tcp_port());
  ASSERT_TRUE(slow.ok());
  const auto bytes = api::encode(frame(7, StateVector::Zero()));
  // Eleven bytes, one every 0.2 s (a send may fail once the server closed).
  for (std::size_t i = 0; i < 11; ++i) {
    slow.send_bytes(&bytes[i], 1);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  // 2.2 s after its first byte the frame is past its 1 s deadline.
  EXPECT_TRUE(slow.closed_by_peer()) << "the dribbling peer kept its connection";
  TcpConn fast(s->tcp_port());
  ASSERT_TRUE(fast.ok());
  ASSERT_TRUE(fast.send_bytes(bytes.data(), bytes.size()));
  const auto answer = fast.recv_frame();
  ASSERT_TRUE(answer);
  EXPECT_EQ(answer->id, 7u);
}

// Work per request is bounded: a batch past its deadline is answered 503.
TEST(Server, ABatchPastItsDeadlineIs503) {
  server::ServerOptions o;
  o.batch_deadline_s = 1e-6;
  auto s = start_server(o);
  ASSERT_TRUE(s);
  std::string many = R"({"queries":[)";
  for (int i = 0; i < 100; ++i) many += std::string(i ? "," : "") + R"({"x":[0,0,0,0,0,0]})";
  many += "]}";
  auto c = client(*s);
  auto r = c.Post("/v1/control/batch", many, "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 503);
  EXPECT_EQ(json::parse(r->body)["error"]["code"], "busy");
  r = c.Post("/v1/control", R"({"x":[0,0,0,0,0,0]})", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

// Issue 29, item 6: batches and slices wait in queues of their own, each
// bounded. 100 of the largest slices sent at once overflow the slice queue
// (held to 4 here: the rest get 503 busy at once, not a wait), and a
// one-query batch sent after them is answered (one shared queue had it wait
// behind the slices, 1.7-2.0 s, or with a bound refused it).
TEST(Server, ASliceFloodNeitherHoldsUpABatchNorQueuesWithoutBound) {
  server::ServerOptions o;
  o.max_queued_batches = 4;
  auto s = start_server(o);
  ASSERT_TRUE(s);
  const std::string slice =
      "GET /v1/slice?axes=0,1&at=0,0,0,0,0,0&lo=-1.5,-1.5&hi=1.5,1.5&res=400 HTTP/1.1\r\n"
      "Host: x\r\n\r\n";
  std::vector<std::unique_ptr<TcpConn>> slices;
  for (int i = 0; i < 100; ++i) {
    slices.push_back(std::make_unique<TcpConn>(s->http_port()));
    ASSERT_TRUE(slices.back()->ok());
    ASSERT_TRUE(slices.back()->send_bytes(slice.data(), slice.size()));
  }
  auto c = client(*s);
  auto r = c.Post("/v1/control/batch", R"({"queries":[{"x":[0,0,0,0,0,0]}]})", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
  int ok = 0, busy = 0;
  for (auto& t : slices) {
    std::string head;
    std::uint8_t ch;
    while (head.find("\r\n") == std::string::npos && t->recv_bytes(&ch, 1))
      head += static_cast<char>(ch);
    ok += head.rfind("HTTP/1.1 200", 0) == 0;
    busy += head.rfind("HTTP/1.1 503", 0) == 0;
  }
  EXPECT_EQ(ok + busy, 100);
  EXPECT_GE(busy, 1);
  EXPECT_GE(ok, 4);
}

TEST(Server, TcpAnswersPipelinedFramesInOrderAsTheFacadeDoes) {
  auto s = start_server();
  ASSERT_TRUE(s);
  TcpConn conn(s->tcp_port());
  ASSERT_TRUE(conn.ok());
  std::mt19937_64 rng(3);
  std::vector<api::RequestFrame> frames;
  std::vector<std::uint8_t> wire;
  for (std::uint32_t i = 0; i < 500; ++i) {
    frames.push_back(frame(1000 + i, testing::random_state_in_box(rng), 0.01 * i));
    const auto b = api::encode(frames.back());
    wire.insert(wire.end(), b.begin(), b.end());
  }
  // One write in uneven pieces, so frames straddle reads.
  for (std::size_t at = 0; at < wire.size();) {
    const std::size_t n = std::min<std::size_t>(wire.size() - at, 1 + (at * 7919) % 300);
    ASSERT_TRUE(conn.send_bytes(wire.data() + at, n));
    at += n;
  }
  int inside = 0;
  for (const api::RequestFrame& f : frames) {
    auto resp = conn.recv_frame();
    ASSERT_TRUE(resp);
    EXPECT_EQ(resp->magic, api::kResponseMagic);
    ASSERT_EQ(resp->id, f.id);
    Control want;
    const EvalStatus st = embedded().evaluate(f.x, f.psi, &want);
    if (st == EvalStatus::kOk) {
      ++inside;
      ASSERT_EQ(resp->status, api::FrameStatus::kOk);
      EXPECT_EQ(resp->region, want.region);
      EXPECT_NEAR(resp->thrust, want.u.thrust, 1e-12);
      EXPECT_NEAR(resp->roll, want.u.roll, 1e-12);
      EXPECT_NEAR(resp->pitch, want.u.pitch, 1e-12);
      EXPECT_NEAR(resp->cost, want.cost, 1e-9);
      EXPECT_LE((resp->v - want.v).cwiseAbs().maxCoeff(), 1e-12);
    } else {
      EXPECT_EQ(resp->status, api::FrameStatus::kOutsideFeasibleSet);
      EXPECT_EQ(resp->region, -1);
      EXPECT_EQ(resp->thrust, 0.0);
    }
  }
  EXPECT_GT(inside, 200);
  // And HTTP gives the same as TCP for the same states.
  auto c = client(*s);
  for (int i = 0; i < 50; ++i) {
    auto r = c.Post("/v1/control", query_body(frames[i].x, frames[i].psi), "application/json");
    ASSERT_TRUE(r);
    Control want;
    if (embedded().evaluate(frames[i].x, frames[i].psi, &want) != EvalStatus::kOk) continue;
    EXPECT_EQ(json::parse(r->body)["region"], want.region);
    EXPECT_DOUBLE_EQ(json::parse(r->body)["u"]["roll"].get<double>(), want.u.roll);
  }
}

TEST(Server, BadTcpFrames) {
  auto s = start_server();
  ASSERT_TRUE(s);
  StateVector zero = StateVector::Zero();
  {  // Non-finite numbers: status 2, the connection stays usable.
    TcpConn conn(s->tcp_port());
    auto bad = frame(7, zero);
    bad.x(2) = std::numeric_limits<double>::quiet_NaN();
    ASSERT_TRUE(conn.send_frame(bad));
    bad.x(2) = 0;
    bad.psi = INFINITY;
    ASSERT_TRUE(conn.send_frame(bad));
    ASSERT_TRUE(conn.send_frame(frame(8, zero)));
    for (std::uint32_t id : {7u, 7u}) {
      auto r = conn.recv_frame();
      ASSERT_TRUE(r);
      EXPECT_EQ(r->id, id);
      EXPECT_EQ(r->status, api::FrameStatus::kBadRequest);
    }
    auto r = conn.recv_frame();
    ASSERT_TRUE(r);
    EXPECT_EQ(r->id, 8u);
    EXPECT_EQ(r->status, api::FrameStatus::kOk);
    EXPECT_DOUBLE_EQ(r->thrust, 9.81);
  }
  {  // Wrong magic: a status-2 reply, then the server closes.
    TcpConn conn(s->tcp_port());
    ASSERT_TRUE(conn.send_frame(frame(1, zero)));
    auto f = frame(2, zero);
    f.magic = 0xDEADBEEF;
    ASSERT_TRUE(conn.send_frame(f));
    ASSERT_TRUE(conn.send_frame(frame(3, zero)));
    auto r1 = conn.recv_frame();
    ASSERT_TRUE(r1);
    EXPECT_EQ(r1->status, api::FrameStatus::kOk);
    auto r2 = conn.recv_frame();
    ASSERT_TRUE(r2);
    EXPECT_EQ(r2->id, 2u);
    EXPECT_EQ(r2->status, api::FrameStatus::kBadRequest);
    EXPECT_TRUE(conn.closed_by_peer());
  }
  {  // Cut off mid-frame: no answer, and others are not held up.
    auto half = std::make_unique<TcpConn>(s->tcp_port());
    const auto b = api::encode(frame(9, zero));
    ASSERT_TRUE(half->send_bytes(b.data(), 30));
    TcpConn other(s->tcp_port());
    ASSERT_TRUE(other.send_frame(frame(10, zero)));
    auto r = other.recv_frame();
    ASSERT_TRUE(r);
    EXPECT_EQ(r->id, 10u);
    half.reset();  // disconnect mid-frame
    ASSERT_TRUE(other.send_frame(frame(11, zero)));
    r = other.recv_frame();
    ASSERT_TRUE(r);
    EXPECT_EQ(r->id, 11u);
  }
}

// A client sending bad frames as fast as it can must not flood the log:
// warnings of one event are limited a second, and the next printed line
// says how many were dropped.
TEST(Server, BadFramesDoNotFloodTheLog) {
  auto s = start_server();
  ASSERT_TRUE(s);
  TcpConn conn(s->tcp_port());
  auto bad = frame(5, StateVector::Zero());
  bad.psi = std::numeric_limits<double>::quiet_NaN();
  ::testing::internal::CaptureStderr();
  constexpr int kBad = 500;
  for (int i = 0; i < kBad; ++i) ASSERT_TRUE(conn.send_frame(bad));
  for (int i = 0; i < kBad; ++i) {
    auto r = conn.recv_frame();
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, api::FrameStatus::kBadRequest);
  }
  const std::string log = ::testing::internal::GetCapturedStderr();
  int lines = 0;
  for (std::size_t at = 0; (at = log.find("\"tcp_bad_request\"", at)) != std::string::npos; ++at)
    ++lines;
  EXPECT_GE(lines, 1);
  // 500 frames take well under a second here; allow for a second boundary.
  EXPECT_LE(lines, 2 * server::kWarnLinesPerSecond) << log.substr(0, 2000);
}

TEST(Server, TooManyTcpConnectionsAreClosedCleanly) {
  server::ServerOptions o;
  o.max_tcp_connections = 2;
  auto s = start_server(o);
  ASSERT_TRUE(s);
  TcpConn a(s->tcp_port()), b(s->tcp_port());
  ASSERT_TRUE(a.send_frame(frame(1, StateVector::Zero())));
  ASSERT_TRUE(b.send_frame(frame(2, StateVector::Zero())));
  ASSERT_TRUE(a.recv_frame());
  ASSERT_TRUE(b.recv_frame());
  TcpConn c(s->tcp_port());
  EXPECT_TRUE(c.closed_by_peer());
  EXPECT_EQ(s->stats().tcp_connections_refused, 1);
  ASSERT_TRUE(a.send_frame(frame(3, StateVector::Zero())));
  auto r = a.recv_frame();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->id, 3u);
}

TEST(Server, ConcurrentClientsAndReloadUnderLoad) {
  auto s = start_server();
  ASSERT_TRUE(s);
  const std::string np2 = testing::store_with_horizon(2);
  const std::string np1 = testing::store_with_horizon(1);
  const std::string corrupt = testing::temp_path("corrupt") + ".fmpc";
  {
    std::ifstream in(np2, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    bytes[bytes.size() / 2] ^= 0x5a;
    std::ofstream(corrupt, std::ios::binary) << bytes;
  }
  const Controller one = Controller::open(np1).value();
  std::atomic<bool> done{false};
  std::atomic<long long> answered{0}, wrong{0};
  // Every answer must be the law of one of the two stores at that state.
  auto matches = [&](const StateVector& x, int region, double thrust) {
    for (const Controller* c : {&embedded(), &one}) {
      Control want;
      if (c->evaluate(x, 0.0, &want) == EvalStatus::kOk && want.region == region &&
          std::abs(want.u.thrust - thrust) < 1e-9)
        return true;
    }
    return false;
  };
  std::vector<std::thread> clients;
  for (int t = 0; t < 4; ++t) {
    clients.emplace_back([&, t] {
      std::mt19937_64 rng(100 + t);
      auto c = client(*s);
      for (int i = 0; i < 400 && !done; ++i) {
        const StateVector x = 0.3 * testing::random_state_in_box(rng);
        auto r = c.Post("/v1/control", query_body(x), "application/json");
        if (!r || r->status != 200) {
          ++wrong;
          continue;
        }
        const json j = json::parse(r->body);
        wrong += !matches(x, j["region"], j["u"]["thrust"]);
        ++answered;
      }
    });
    clients.emplace_back([&, t] {
      std::mt19937_64 rng(200 + t);
      TcpConn conn(s->tcp_port());
      for (std::uint32_t i = 0; i < 400 && !done; ++i) {
        const StateVector x = 0.3 * testing::random_state_in_box(rng);
        if (!conn.send_frame(frame(i, x))) {
          ++wrong;
          break;
        }
        auto r = conn.recv_frame();
        if (!r || r->id != i || r->status != api::FrameStatus::kOk) {
          ++wrong;
          break;
        }
        wrong += !matches(x, r->region, r->thrust);
        ++answered;
      }
    });
  }
  for (int k = 0; k < 3; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    EXPECT_TRUE(s->reload(k % 2 == 0 ? np1 : np2));
    EXPECT_FALSE(s->reload(corrupt));  // refused; the last good store keeps serving
    EXPECT_FALSE(s->reload("/nonexistent.fmpc"));
  }
  for (auto& th : clients) th.join();
  done = true;
  std::filesystem::remove(corrupt);
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(answered, 8 * 400);
  EXPECT_EQ(s->stats().reloads, 3);
  EXPECT_EQ(s->stats().reload_failures, 6);
  EXPECT_EQ(s->store_path(), np1);
  auto c = client(*s);
  auto r = c.Get("/v1/store");
  ASSERT_TRUE(r);
  EXPECT_EQ(json::parse(r->body)["problem"]["Np"], 1);
}

TEST(Server, RefusesBadOptionsAndBusyPorts) {
  server::ServerOptions o;
  o.store_path = "/nonexistent.fmpc";
  EXPECT_FALSE(server::Server::start(o));
  auto s = start_server();
  ASSERT_TRUE(s);
  server::ServerOptions busy;
  busy.store_path = testing::store_with_horizon(2);
  busy.http = {"127.0.0.1", s->http_port(), true};
  busy.tcp.port = 0;
  auto clash = server::Server::start(busy);
  ASSERT_FALSE(clash);
  EXPECT_NE(clash.error().message.find(std::to_string(s->http_port())), std::string::npos);
  for (const char* bad : {"8080", "host:", ":80", "h:99999", "h:12x"})
    EXPECT_FALSE(server::parse_endpoint(bad)) << bad;
  EXPECT_EQ(server::parse_endpoint("0.0.0.0:81").value().port, 81);
  EXPECT_FALSE(server::parse_endpoint("off").value().enabled);
}

TEST(Server, StopLetsInFlightRequestsFinish) {
  server::ServerOptions o;
  o.batch_deadline_s = 120;  // about the stop, not the deadline (slow under the sanitizers)
  auto s = start_server(o);
  ASSERT_TRUE(s);
  std::string many = R"({"queries":[)";
  for (int i = 0; i < 5000; ++i) many += std::string(i ? "," : "") + R"({"x":[0.1,0,0,0,0,0]})";
  many += "]}";
  std::atomic<int> status{0};
  std::thread t([&] {
    auto c = client(*s);
    auto r = c.Post("/v1/control/batch", many, "application/json");
    status = r ? r->status : -1;
  });
  // Stop only once the batch is being answered (the server counts its
  // lookups) or has been: then it is in flight, and a stop that cut it
  // would leave the client without an answer.
  auto lookups = [&] {
    auto r = client(*s).Get("/metrics");
    const std::string key = "flatmpc_lookup_duration_seconds_count ";
    const auto at = r ? r->body.find(key) : std::string::npos;
    return at == std::string::npos ? 0LL : std::atoll(r->body.c_str() + at + key.size());
  };
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (lookups() == 0 && status == 0 && std::chrono::steady_clock::now() < give_up) {
  }
  ASSERT_TRUE(lookups() > 0 || status != 0) << "the batch never started";
  s->stop();
  t.join();
  EXPECT_EQ(status, 200);
}

}  // namespace
}  // namespace flatmpc

namespace flatmpc {
namespace {

// The hex blocks of docs/protocol.md's "Test vector" section, in order.
std::vector<std::string> documented_vectors() {
  std::ifstream in(FLATMPC_DATA_DIR "/../docs/protocol.md");
  std::string line, block;
  std::vector<std::string> blocks;
  bool in_section = false;
  while (std::getline(in, line)) {
    if (line.rfind("## ", 0) == 0) in_section = line == "## Test vector";
    if (!in_section) continue;
    const bool hex = line.rfind("    ", 0) == 0 &&
                     line.find_first_not_of("0123456789abcdef ", 4) == std::string::npos;
    if (hex) {
      for (char c : line)
        if (c != ' ') block += c;
    } else if (!block.empty()) {
      blocks.push_back(block);
      block.clear();
    }
  }
  if (!block.empty()) blocks.push_back(block);
  return blocks;
}

template <std::size_t N>
std::string hex(const std::array<std::uint8_t, N>& bytes) {
  static const char* digits = "0123456789abcdef";
  std::string out;
  for (std::uint8_t b : bytes) {
    out += digits[b >> 4];
    out += digits[b & 15];
  }
  return out;
}

TEST(Protocol, DocumentedTestVectors) {
  const std::vector<std::string> v = documented_vectors();
  ASSERT_EQ(v.size(), 3u);
  StateVector x;
  x << 0.5, -0.3, 0.2, 0, 0, 0;
  EXPECT_EQ(hex(api::encode(frame(1, x, 0.25))), v[0]);
  const api::RequestFrame hover = frame(3, StateVector::Zero());
  EXPECT_EQ(hex(api::encode(hover)), v[1]);
  // Decoding is the inverse of encoding.
  const api::RequestFrame back = api::decode_request(api::encode(frame(1, x, 0.25)));
  EXPECT_EQ(back.id, 1u);
  EXPECT_EQ(back.x, x);
  EXPECT_EQ(back.psi, 0.25);

  auto s = start_server();
  ASSERT_TRUE(s);
  TcpConn conn(s->tcp_port());
  ASSERT_TRUE(conn.send_frame(hover));
  std::array<std::uint8_t, api::kResponseBytes> got{};
  ASSERT_TRUE(conn.recv_bytes(got.data(), got.size()));
  EXPECT_EQ(hex(got), v[2]);
  EXPECT_EQ(hex(api::encode(api::decode_response(got))), v[2]);
}

}  // namespace
}  // namespace flatmpc
