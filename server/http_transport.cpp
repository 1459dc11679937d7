#include "http_transport.hpp"

#include <strings.h>
#include <algorithm>
#include <atomic>
#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <cerrno>
#include <chrono>
#include <mutex>
#include <optional>
#include <thread>

namespace flatmpc::server {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = net::ip::tcp;
using Clock = std::chrono::steady_clock;

const std::string* HttpRequest::header(std::string_view name) const {
  for (const auto& [k, v] : headers) {
    if (k.size() == name.size() && ::strncasecmp(k.data(), name.data(), k.size()) == 0) return &v;
  }
  return nullptr;
}

namespace {

std::chrono::steady_clock::duration seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

}  // namespace

class Session;

class HttpTransport::Impl {
 public:
  Impl(const HttpLimits& limits, HttpHandlers handlers)
      : limits_(limits), handlers_(std::move(handlers)) {
    for (const HttpLimits::Lane& lane : limits.lanes) {
      lanes_.push_back(std::make_unique<net::thread_pool>(std::max(1, lane.threads)));
      held_.push_back(std::make_unique<std::atomic<int>>(0));
    }
    // One io_context a thread, each connection on one of them: its
    // completions never hop threads (on 2 cores, 8 threads sharing one
    // context took the median from 80 to 167 us).
    for (int i = 0; i < std::max(1, limits.threads); ++i)
      contexts_.push_back(std::make_unique<net::io_context>(1));
  }

  index::Result<int> listen(const Endpoint& e) {
    beast::error_code ec;
    const auto address = net::ip::make_address(e.host, ec);
    if (ec) return index::make_error(index::ErrorCode::kInvalidArgument, "bad http host " + e.host);
    const tcp::endpoint at(address, static_cast<unsigned short>(e.port));
    acceptor_ = std::make_unique<tcp::acceptor>(*contexts_[0]);
    retry_ = std::make_unique<net::steady_timer>(*contexts_[0]);
    acceptor_->open(at.protocol(), ec);
    // SO_REUSEADDR only: a second server on a busy port must fail to bind.
    if (!ec) acceptor_->set_option(net::socket_base::reuse_address(true), ec);
    if (!ec) acceptor_->bind(at, ec);
    if (!ec) acceptor_->listen(net::socket_base::max_listen_connections, ec);
    if (ec) {
      return index::make_error(
          index::ErrorCode::kIo,
          "cannot bind http " + e.host + ":" + std::to_string(e.port) + " (" + ec.message() + ")");
    }
    const auto bound = acceptor_->local_endpoint(ec);
    if (ec) return index::make_error(index::ErrorCode::kIo, "http listener: " + ec.message());
    return static_cast<int>(bound.port());
  }

  void run() {
    accept();
    for (auto& c : contexts_) {
      guards_.emplace_back(net::make_work_guard(*c));
      threads_.emplace_back([ctx = c.get()] { ctx->run(); });
    }
  }

  // Long requests (a batch, a slice) run on their lane's threads, off the
  // connection's. enter_lane() counts a request in, false when the lane
  // holds its most already; leave_lane() counts it out.
  int num_lanes() const { return static_cast<int>(lanes_.size()); }
  net::thread_pool& lane_pool(int lane) { return *lanes_[lane]; }
  bool enter_lane(int lane) {
    if (held_[lane]->fetch_add(1) < limits_.lanes[lane].max_held) return true;
    --*held_[lane];
    return false;
  }
  void leave_lane(int lane) { --*held_[lane]; }

  void stop();

  const HttpLimits& limits() const { return limits_; }
  const HttpHandlers& handlers() const { return handlers_; }
  bool stopping() const { return stopping_; }
  void opened() { ++open_; }
  void closed() { --open_; }
  void leaving(int delta) { leaving_ += delta; }

 private:
  void accept();
  // At the cap: ask the longest-idle connection to close; false when every
  // connection is busy.
  bool evict_idle();

  HttpLimits limits_;
  HttpHandlers handlers_;
  std::atomic<bool> stopping_{false};
  std::atomic<int> open_{0};
  std::atomic<int> leaving_{0};  // asked to close (evicted), not closed yet
  std::mutex sessions_mutex_;
  std::vector<std::weak_ptr<Session>> sessions_;
  std::vector<std::thread> threads_;
  std::vector<std::unique_ptr<net::thread_pool>> lanes_;
  std::vector<std::unique_ptr<std::atomic<int>>> held_;  // per lane: running and waiting
  // Declared last: destroyed first, with the handlers still queued in them
  // (whose sessions count themselves out above).
  std::vector<std::unique_ptr<net::io_context>> contexts_;
  std::vector<net::executor_work_guard<net::io_context::executor_type>> guards_;
  std::size_t next_context_ = 0;
  std::unique_ptr<tcp::acceptor> acceptor_;
  std::unique_ptr<net::steady_timer> retry_;

  friend class Session;
};

// One connection: wait for a request (idle), read it within the request
// deadline, answer it, and go on while the peer keeps the connection alive.
class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(tcp::socket socket, HttpTransport::Impl& owner)
      : owner_(owner), stream_(std::move(socket)) {
    owner_.opened();
    beast::error_code ec;
    stream_.socket().set_option(tcp::no_delay(true), ec);  // DEPENDENCIES.md: 88 ms stalls
    const auto peer = stream_.socket().remote_endpoint(ec);
    remote_ = ec ? std::string() : peer.address().to_string();
    // Idle from its accept: under a burst, the connections accepted but not
    // yet started by their threads are what can make room (before, none of
    // them could, and a new client found nothing to evict and was closed).
    // An eviction is posted to the same thread after the start, so it
    // cancels the first read.
    idle_since_ = Clock::now().time_since_epoch().count();
    idle_ = true;
  }
  ~Session() {
    if (left_) owner_.leaving(-1);
    owner_.closed();
  }

  void start() {
    net::dispatch(stream_.get_executor(), [self = shared_from_this()] { self->wait_request(); });
  }

  // Idle and not asked to close already: what evict_idle() may choose.
  bool evictable() const { return idle_ && !evicting_; }
  Clock::time_point idle_since() const { return Clock::time_point(Clock::duration(idle_since_)); }
  // From another thread: end the wait of an idle connection (evicted, or
  // the server stopping); a request being served is left to finish. False
  // when another caller asked first: each eviction then frees its own
  // connection (before, a burst of accepts chose the same one again and
  // again until it had closed, and the sessions outgrew the cap).
  // Until it has closed (or a request came first), the connection counts
  // as leaving: a new one is let in for it without another eviction.
  bool end_if_idle() {
    bool asked = false;
    if (!idle_ || !evicting_.compare_exchange_strong(asked, true)) return false;
    owner_.leaving(+1);
    net::post(stream_.get_executor(), [self = shared_from_this()] {
      if (self->idle_) {
        self->idle_ = false;  // closing: not to be chosen again
        self->left_ = true;   // counted out as it is destroyed
        self->stream_.cancel();
      } else {
        self->owner_.leaving(-1);  // a request came first: it is served
      }
      self->evicting_ = false;
    });
    return true;
  }

 private:
  void wait_request() {
    if (owner_.stopping()) return close();
    if (buffer_.size() > 0) return read_header();  // pipelined: already here
    idle_since_ = Clock::now().time_since_epoch().count();
    idle_ = true;
    stream_.expires_after(seconds(owner_.limits().idle_timeout_s));
    stream_.async_read_some(buffer_.prepare(4096),
                            [self = shared_from_this()](beast::error_code ec, std::size_t n) {
                              self->idle_ = false;
                              if (ec) return self->close();  // silent, gone, or evicted
                              self->buffer_.commit(n);
                              self->read_header();
                            });
  }

  void read_header() {
    // One deadline for the whole request, from its first byte.
    stream_.expires_after(seconds(owner_.limits().request_timeout_s));
    collect_header();
  }

  // The header section is gathered whole before Beast parses it, so that
  // what Beast would accept silently is refused as nginx refuses it: a
  // folded line (obs-fold, which Beast joins). A section over the limit is
  // left to the parser (431).
  void collect_header() {
    const auto data = buffer_.data();
    const std::string_view bytes(static_cast<const char*>(data.data()), data.size());
    const auto end = bytes.find("\r\n\r\n");
    if (end == std::string_view::npos && bytes.size() <= owner_.limits().max_header_bytes) {
      stream_.async_read_some(buffer_.prepare(4096),
                              [self = shared_from_this()](beast::error_code ec, std::size_t n) {
                                if (ec) return self->failed(ec);
                                self->buffer_.commit(n);
                                self->collect_header();
                              });
      return;
    }
    if (end != std::string_view::npos) {
      const std::string_view section = bytes.substr(0, end + 2);
      if (section.find("\r\n ") != std::string_view::npos ||
          section.find("\r\n\t") != std::string_view::npos)
        return refuse(400, "a folded header line (obs-fold)");
    }
    parse_header();
  }

  // Answers status with message and closes (the request is not read on).
  void refuse(int status, const std::string& message) {
    HttpResponse r;
    owner_.handlers().protocol_error(status, message, &r);
    r.close = true;
    keep_alive_ = false;
    respond(r);
  }

  void parse_header() {
    parser_.emplace();
    parser_->header_limit(static_cast<std::uint32_t>(owner_.limits().max_header_bytes));
    parser_->body_limit(owner_.limits().max_body_bytes);
    http::async_read_header(
        stream_, buffer_, *parser_,
        [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_header(ec); });
  }

  void on_header(beast::error_code ec) {
    if (ec) return failed(ec);
    const auto& h = parser_->get();
    request_ = HttpRequest{};
    request_.method = std::string(h.method_string());
    request_.target = std::string(h.target());
    request_.path = request_.target.substr(0, request_.target.find('?'));
    for (const auto& f : h) request_.headers.emplace_back(f.name_string(), f.value());
    request_.remote = remote_;
    version_ = h.version();
    keep_alive_ = h.keep_alive();
    // What nginx refuses and Beast takes: HTTP/1.1 without Host (RFC 9112
    // 3.2), and Content-Length given twice (a request-smuggling vector
    // behind a front that reads the other one).
    if (version_ >= 11 && h.count(http::field::host) == 0)
      return refuse(400, "an HTTP/1.1 request without Host");
    if (h.count(http::field::content_length) > 1) return refuse(400, "a repeated Content-Length");
    HttpResponse refusal;
    if (owner_.handlers().check_head && owner_.handlers().check_head(request_, &refusal)) {
      refusal.close = true;
      return respond(refusal);
    }
    if (parser_->is_done()) return on_body({});
    http::async_read(
        stream_, buffer_, *parser_,
        [self = shared_from_this()](beast::error_code e, std::size_t) { self->on_body(e); });
  }

  void on_body(beast::error_code ec) {
    if (ec) return failed(ec);
    request_.body = std::move(parser_->get().body());
    parser_.reset();
    const int lane = owner_.handlers().lane ? owner_.handlers().lane(request_) : -1;
    if (lane >= 0 && lane < owner_.num_lanes()) {
      if (!owner_.enter_lane(lane)) {
        HttpResponse busy;
        owner_.handlers().busy(request_, &busy);
        return respond(busy);
      }
      // Off this connection's thread, so that the others on it go on; the
      // answer comes back to it. Nothing else touches the session meanwhile
      // (it is neither idle nor reading).
      net::post(owner_.lane_pool(lane), [self = shared_from_this(), lane] {
        auto response = std::make_shared<HttpResponse>();
        self->owner_.handlers().handle(self->request_, response.get());
        self->owner_.leave_lane(lane);
        net::post(self->stream_.get_executor(), [self, response] { self->respond(*response); });
      });
      return;
    }
    HttpResponse response;
    owner_.handlers().handle(request_, &response);
    respond(response);
  }

  void failed(beast::error_code ec) {
    if (ec == beast::error::timeout) {
      return close();  // the stream is closed already: nothing can be answered
    }
    if (ec == http::error::end_of_stream || ec == net::error::eof ||
        ec == net::error::operation_aborted || ec == net::error::connection_reset)
      return close();
    HttpResponse r;
    const bool headers = ec == http::error::header_limit;
    const bool body = ec == http::error::body_limit;
    owner_.handlers().protocol_error(
        headers ? 431 : (body ? 413 : 400),
        headers ? "header section larger than " + std::to_string(owner_.limits().max_header_bytes) +
                      " bytes"
                : (body ? "body larger than " + std::to_string(owner_.limits().max_body_bytes) +
                              " bytes"
                        : "malformed request"),
        &r);
    r.close = true;
    respond(r);
  }

  void respond(const HttpResponse& r) {
    const bool keep = keep_alive_ && !r.close && !owner_.stopping();
    response_ = {};
    response_.version(version_);
    response_.result(static_cast<unsigned>(r.status));
    response_.set(http::field::content_type, r.content_type);
    for (const auto& [name, value] : r.headers) response_.set(name, value);
    response_.body() = r.body;
    response_.keep_alive(keep);
    response_.prepare_payload();
    stream_.expires_after(seconds(owner_.limits().write_timeout_s));
    http::async_write(stream_, response_,
                      [self = shared_from_this(), keep](beast::error_code ec, std::size_t) {
                        if (ec) return self->close();
                        if (!keep) return self->linger_close();
                        self->wait_request();
                      });
  }

  // After a last answer: send FIN, then read and drop what the peer still
  // sends (an unread body) until it closes, as nginx's lingering close does,
  // so that the kernel does not answer unread input with RST, which destroys
  // the answer in flight: a client that writes a whole body over the limit
  // before reading (Python's http.client) gets its 413. Bounded: at most
  // kLingerBytes and kLingerTime, then the close.
  static constexpr std::size_t kLingerBytes = 64u << 20;
  static constexpr auto kLingerTime = std::chrono::seconds(2);
  void linger_close() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    if (ec) return close();
    drain_deadline_ = Clock::now() + kLingerTime;
    // Only a lingering connection holds a buffer to drain into (16 KiB on
    // each of 1,500 open connections was 18 MB).
    drain_buffer_ = std::make_unique<char[]>(kDrainChunk);
    drain();
  }
  void drain() {
    if (Clock::now() >= drain_deadline_ || drained_ > kLingerBytes || owner_.stopping())
      return close();
    stream_.expires_at(drain_deadline_);
    stream_.async_read_some(net::buffer(drain_buffer_.get(), kDrainChunk),
                            [self = shared_from_this()](beast::error_code ec, std::size_t n) {
                              if (ec) return self->close();
                              self->drained_ += n;
                              self->drain();
                            });
  }

  void close() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
    stream_.close();
  }

  HttpTransport::Impl& owner_;
  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  http::response<http::string_body> response_;
  HttpRequest request_;
  std::string remote_;
  unsigned version_ = 11;
  bool keep_alive_ = true;
  std::atomic<bool> idle_{false};
  std::atomic<bool> evicting_{false};
  std::atomic<bool> left_{false};  // evicted: owner_'s leaving count holds it
  std::atomic<Clock::rep> idle_since_{0};
  Clock::time_point drain_deadline_;
  std::size_t drained_ = 0;
  static constexpr std::size_t kDrainChunk = 16 * 1024;
  std::unique_ptr<char[]> drain_buffer_;
};

void HttpTransport::Impl::accept() {
  net::io_context& home = *contexts_[next_context_++ % contexts_.size()];
  acceptor_->async_accept(home, [this](beast::error_code ec, tcp::socket socket) {
    if (stopping_ || !acceptor_->is_open()) return;
    if (ec) {
      // Out of descriptors (EMFILE, ENFILE): free one, as nginx drains its
      // idle keep-alive connections, since nothing else would until
      // connections time out, and the waiting clients (in the kernel's
      // queue) would wait for that (5 s under the attack soak). Then try
      // again shortly rather than spin.
      const bool out_of_descriptors = ec == net::error::no_descriptors || ec.value() == ENFILE;
      const bool freed = out_of_descriptors && evict_idle();
      retry_->expires_after(std::chrono::milliseconds(freed ? 2 : 50));
      retry_->async_wait([this](beast::error_code) {
        if (!stopping_) accept();
      });
      return;
    }
    // Those asked to close already make room for as many new ones.
    if (open_ - leaving_ >= limits_.max_connections && !evict_idle()) {
      beast::error_code ignored;
      socket.close(ignored);
    } else {
      auto s = std::make_shared<Session>(std::move(socket), *this);
      {
        std::lock_guard<std::mutex> lock(sessions_mutex_);
        std::erase_if(sessions_, [](const std::weak_ptr<Session>& w) { return w.expired(); });
        sessions_.push_back(s);
      }
      s->start();
    }
    accept();
  });
}

bool HttpTransport::Impl::evict_idle() {
  // Rarely more than one pass: a connection chosen can turn busy (or be
  // chosen by a stopping server) before it is asked.
  for (int pass = 0; pass < 4; ++pass) {
    std::shared_ptr<Session> oldest;
    {
      std::lock_guard<std::mutex> lock(sessions_mutex_);
      for (const auto& w : sessions_) {
        auto s = w.lock();
        if (s && s->evictable() && (!oldest || s->idle_since() < oldest->idle_since())) oldest = s;
      }
    }
    if (!oldest) return false;
    if (oldest->end_if_idle()) return true;
  }
  return false;
}

void HttpTransport::Impl::stop() {
  if (stopping_.exchange(true)) return;
  net::post(acceptor_->get_executor(), [this] {
    beast::error_code ec;
    acceptor_->close(ec);
    retry_->cancel();
  });
  {
    std::lock_guard<std::mutex> lock(sessions_mutex_);
    for (const auto& w : sessions_) {
      if (auto s = w.lock()) s->end_if_idle();
    }
  }
  // Requests being served finish (their answers close the connection).
  for (int i = 0; i < 600 && open_ > 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  for (auto& lane : lanes_) {
    lane->stop();
    lane->join();
  }
  for (auto& c : contexts_) c->stop();
  for (auto& t : threads_) {
    if (t.joinable()) t.join();
  }
}

index::Result<std::unique_ptr<HttpTransport>> HttpTransport::start(const Endpoint& endpoint,
                                                                   const HttpLimits& limits,
                                                                   HttpHandlers handlers) {
  std::unique_ptr<HttpTransport> t(new HttpTransport);
  t->impl_ = std::make_shared<Impl>(limits, std::move(handlers));
  auto port = t->impl_->listen(endpoint);
  if (!port) return port.error();
  t->port_ = port.value();
  t->impl_->run();
  return t;
}

HttpTransport::~HttpTransport() {
  stop();
}

void HttpTransport::stop() {
  if (impl_) impl_->stop();
}

}  // namespace flatmpc::server
