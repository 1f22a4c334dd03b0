#include "wenv/endpoint.hpp"

#include <httplib.h>

#include <utility>  // before asio: its awaitable.hpp uses std::exchange without including it

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <deque>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

#include "wenv/protocol.hpp"

namespace cargotwin::wenv {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace bhttp = beast::http;
using tcp = net::ip::tcp;

bool is_loopback_host(const std::string& h) { return h == "127.0.0.1" || h == "localhost" || h == "::1" || h.rfind("127.", 0) == 0; }

namespace {

// a browser page served from this machine (the course's own pages are): http(s)://localhost[:port]
bool loopback_origin(const std::string& o) {
  for (const char* p : {"http://localhost", "http://127.0.0.1", "http://[::1]", "https://localhost", "https://127.0.0.1"}) {
    const std::string s(p);
    if (o.rfind(s, 0) == 0 && (o.size() == s.size() || o[s.size()] == ':')) return true;
  }
  return false;
}

bool host_header_ok(const std::string& h, int port) {
  const std::string p = ":" + std::to_string(port);
  for (const char* name : {"127.0.0.1", "localhost", "[::1]"})
    if (h == std::string(name) + p || (port == 80 && h == name)) return true;
  return false;
}

struct Hub;

// one WebSocket client; lives while an operation of its own is pending on the hub's io_context
class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(tcp::socket s, Hub& hub, std::uint64_t id) : ws_(std::move(s)), hub_(hub), id_(id) {}
  void run();
  void send(std::shared_ptr<const std::string> m);
  void close() {
    beast::error_code ec;
    beast::get_lowest_layer(ws_).socket().shutdown(tcp::socket::shutdown_both, ec);
    beast::get_lowest_layer(ws_).socket().close(ec);
  }
  std::uint64_t id() const { return id_; }

 private:
  void on_request(beast::error_code ec);
  void do_read();
  void on_read(beast::error_code ec);
  void do_write();
  void gone();

  websocket::stream<beast::tcp_stream> ws_;
  Hub& hub_;
  std::uint64_t id_;
  beast::flat_buffer buf_;
  bhttp::request<bhttp::string_body> req_;
  bhttp::response<bhttp::string_body> refusal_;
  std::deque<std::shared_ptr<const std::string>> out_;
  bool open_ = false, gone_ = false;
};

struct Hub {
  net::io_context ioc{1};
  tcp::acceptor acceptor{ioc};
  std::thread thread;
  std::shared_ptr<Link> link;
  bool loopback = true;
  std::uint64_t next_id = 0;
  std::map<std::uint64_t, std::weak_ptr<Session>> sessions;  // the io_context's thread only

  int bind(const std::string& host, int port) {
    const auto addr = net::ip::make_address(host == "localhost" ? "127.0.0.1" : host);
    const tcp::endpoint ep{addr, static_cast<unsigned short>(port)};
    acceptor.open(ep.protocol());
    acceptor.set_option(net::socket_base::reuse_address(true));
    acceptor.bind(ep);
    acceptor.listen();
    return acceptor.local_endpoint().port();
  }
  void accept() {
    acceptor.async_accept([this](beast::error_code ec, tcp::socket s) {
      if (!ec) {
        if (sessions.size() >= static_cast<std::size_t>(max_clients)) {
          beast::error_code e2;
          s.close(e2);  // full: the client sees the connection closed
        } else {
          std::make_shared<Session>(std::move(s), *this, ++next_id)->run();
        }
      }
      if (acceptor.is_open()) accept();
    });
  }
  void broadcast(const std::string& text) {
    auto m = std::make_shared<const std::string>(text);
    net::post(ioc, [this, m] {
      for (auto& [id, w] : sessions)
        if (auto s = w.lock()) s->send(m);
    });
  }
  void unicast(std::uint64_t id, const std::string& text) {
    auto m = std::make_shared<const std::string>(text);
    net::post(ioc, [this, id, m] {
      if (auto it = sessions.find(id); it != sessions.end())
        if (auto s = it->second.lock()) s->send(m);
    });
  }
};

void Session::run() {
  // the upgrade request first, read by hand to look at its Origin before accepting
  beast::get_lowest_layer(ws_).expires_after(std::chrono::seconds(10));
  bhttp::async_read(ws_.next_layer(), buf_, req_, [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_request(ec); });
}

void Session::on_request(beast::error_code ec) {
  if (ec) return;
  const std::string origin(req_[bhttp::field::origin]);
  if (!websocket::is_upgrade(req_) || (hub_.loopback && !origin.empty() && !loopback_origin(origin))) {
    refusal_ = bhttp::response<bhttp::string_body>{websocket::is_upgrade(req_) ? bhttp::status::forbidden : bhttp::status::upgrade_required,
                                                   req_.version()};
    refusal_.set(bhttp::field::content_type, "application/json");
    refusal_.body() = websocket::is_upgrade(req_) ? R"({"error":"a page from another site may not drive the robot","allowed":"Origin http://localhost or none"})"
                                                  : R"({"error":"this port speaks WebSocket only","allowed":"a WebSocket upgrade on any path; HTTP moves go to the HTTP port's POST /api/move"})";
    refusal_.prepare_payload();
    refusal_.keep_alive(false);
    bhttp::async_write(ws_.next_layer(), refusal_, [self = shared_from_this()](beast::error_code, std::size_t) { self->close(); });
    return;
  }
  beast::get_lowest_layer(ws_).expires_never();
  ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
  // bigger than a command may be, so that an oversized one gets the JSON error; far bigger: dropped
  ws_.read_message_max(64 * 1024);
  ws_.async_accept(req_, [self = shared_from_this()](beast::error_code e) {
    if (e) return;
    self->open_ = true;
    self->hub_.sessions[self->id_] = self;
    self->do_read();
  });
}

void Session::do_read() {
  ws_.async_read(buf_, [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_read(ec); });
}

void Session::gone() {
  if (gone_) return;
  gone_ = true;
  hub_.sessions.erase(id_);
  Incoming in;
  in.kind = Incoming::disconnect;
  in.client = id_;
  hub_.link->push(std::move(in));
}

void Session::on_read(beast::error_code ec) {
  if (ec) {
    gone();
    return;
  }
  Incoming in;
  in.kind = ws_.got_text() ? Incoming::text : Incoming::binary;
  in.origin = Origin::websocket;
  in.client = id_;
  in.body = beast::buffers_to_string(buf_.data());
  buf_.consume(buf_.size());
  // a flood beyond what the executor takes at a tick: refused here, answered at once
  if (!hub_.link->push(std::move(in))) send(std::make_shared<const std::string>(json_error()));
  do_read();
}

void Session::send(std::shared_ptr<const std::string> m) {
  if (!open_ || gone_) return;
  if (out_.size() >= max_queued) {
    // a client that does not read: cut off rather than keep its backlog
    gone();
    close();
    return;
  }
  out_.push_back(std::move(m));
  if (out_.size() == 1) do_write();
}

void Session::do_write() {
  ws_.text(true);
  ws_.async_write(net::buffer(*out_.front()), [self = shared_from_this()](beast::error_code ec, std::size_t) {
    if (ec) return;  // the read side sees the connection go
    self->out_.pop_front();
    if (!self->out_.empty()) self->do_write();
  });
}

}  // namespace

struct Endpoint::Impl {
  std::shared_ptr<Link> link;
  EndpointOptions o;
  Hub hub;
  httplib::Server http;
  std::thread http_thread;
  int ws_port = 0, http_port = 0;
  bool started = false;
  std::mutex wait_mu;
  std::vector<std::weak_ptr<Waiter>> waiting;
  bool stopping = false;

  void json_reply(httplib::Response& res, int status, const std::string& body) {
    res.status = status;
    res.set_header("Cache-Control", "no-store");
    res.set_content(body, "application/json");
  }

  void routes() {
    http.set_payload_max_length(64 * 1024);
    http.set_read_timeout(5, 0);
    http.set_write_timeout(5, 0);
    http.new_task_queue = [] { return new httplib::ThreadPool(max_clients); };
    auto host_ok = [this](const httplib::Request& req, httplib::Response& res) {
      if (!is_loopback_host(o.host) || host_header_ok(req.get_header_value("Host"), http_port)) return true;
      json_reply(res, 421, R"({"error":"this Host is not this server","allowed":"127.0.0.1:PORT or localhost:PORT"})");
      return false;
    };
    http.Post("/api/move", [this, host_ok](const httplib::Request& req, httplib::Response& res) {
      if (!host_ok(req, res)) return;
      auto w = std::make_shared<Waiter>();
      {
        std::lock_guard<std::mutex> lk(wait_mu);
        if (stopping) {
          json_reply(res, 503, json_error());
          return;
        }
        std::erase_if(waiting, [](const auto& p) { return p.expired(); });
        waiting.push_back(w);
      }
      Incoming in;
      in.kind = Incoming::text;
      in.origin = Origin::http;
      in.body = req.body;
      in.waiter = w;
      if (!link->push(std::move(in))) {
        json_reply(res, 200, json_error());
        return;
      }
      // held until the move ends (WEnv's synchronous form)
      const auto a = w->wait(o.http_hold_max_s);
      json_reply(res, a ? 200 : 504, a ? *a : json_error());
    });
    http.Get("/api/wenv/state", [this, host_ok](const httplib::Request& req, httplib::Response& res) {
      if (!host_ok(req, res)) return;
      json_reply(res, 200, link->state());
    });
    http.Get("/", [this, host_ok](const httplib::Request& req, httplib::Response& res) {
      if (!host_ok(req, res)) return;
      if (!o.page_url.empty()) {
        res.set_redirect(o.page_url);
        return;
      }
      res.set_content(
          "<!doctype html><meta charset=utf-8><title>cargotwin WEnv</title><h1>cargotwin: a WEnv-compatible endpoint</h1>"
          "<p>WebSocket on port " + std::to_string(ws_port) + " (any path); POST /api/move here; the state at "
          "<a href=/api/wenv/state>/api/wenv/state</a>. The live page is served by <code>cargotwin serve --wenv</code>.</p>",
          "text/html; charset=utf-8");
    });
    http.set_error_handler([this](const httplib::Request&, httplib::Response& res) {
      if (!res.body.empty()) return;
      json_reply(res, res.status,
                 res.status == 404 ? R"({"error":"no such route","allowed":"POST /api/move, GET /, GET /api/wenv/state"})"
                                   : R"({"endmove":"JSON error","move":"unknown"})");
    });
    http.set_exception_handler([this](const httplib::Request&, httplib::Response& res, std::exception_ptr) { json_reply(res, 500, json_error()); });
  }
};

Endpoint::Endpoint(std::shared_ptr<Link> link, EndpointOptions o) : impl_(std::make_unique<Impl>()) {
  impl_->link = std::move(link);
  impl_->o = std::move(o);
  impl_->hub.link = impl_->link;
  impl_->hub.loopback = is_loopback_host(impl_->o.host);
}

Endpoint::~Endpoint() { stop(); }

void Endpoint::start() {
  auto& I = *impl_;
  try {
    I.ws_port = I.hub.bind(I.o.host, I.o.ws_port);
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot listen for WebSocket clients on " + I.o.host + ":" + std::to_string(I.o.ws_port) + " (" + e.what() + ")");
  }
  I.routes();
  if (I.o.http_port == 0) {
    I.http_port = I.http.bind_to_any_port(I.o.host);
  } else {
    I.http_port = I.http.bind_to_port(I.o.host, I.o.http_port) ? I.o.http_port : -1;
  }
  if (I.http_port <= 0) throw std::runtime_error("cannot listen for HTTP on " + I.o.host + ":" + std::to_string(I.o.http_port) + " (in use?)");
  Hub* hub = &I.hub;
  I.link->set_websocket([hub](const std::string& t) { hub->broadcast(t); }, [hub](std::uint64_t id, const std::string& t) { hub->unicast(id, t); });
  I.hub.accept();
  I.hub.thread = std::thread([hub] { hub->ioc.run(); });
  I.http_thread = std::thread([&I] { I.http.listen_after_bind(); });
  I.started = true;
}

void Endpoint::stop() {
  auto& I = *impl_;
  if (!I.started) return;
  I.started = false;
  I.link->set_websocket(nullptr, nullptr);
  {
    // requests still held: answered now, so that the HTTP server's workers can end
    std::lock_guard<std::mutex> lk(I.wait_mu);
    I.stopping = true;
    for (auto& w : I.waiting)
      if (auto p = w.lock()) p->answer(json_error());
  }
  I.http.stop();
  if (I.http_thread.joinable()) I.http_thread.join();
  net::post(I.hub.ioc, [hub = &I.hub] {
    beast::error_code ec;
    hub->acceptor.close(ec);
    for (auto& [id, w] : hub->sessions)
      if (auto s = w.lock()) s->close();
  });
  // let the closes run, then stop whatever is left
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  I.hub.ioc.stop();
  if (I.hub.thread.joinable()) I.hub.thread.join();
}

int Endpoint::ws_port() const { return impl_->ws_port; }
int Endpoint::http_port() const { return impl_->http_port; }

std::string Endpoint::describe() const {
  const std::string h = impl_->o.host.find(':') != std::string::npos ? "[" + impl_->o.host + "]" : impl_->o.host;
  return "ws://" + h + ":" + std::to_string(impl_->ws_port) + "/ and http://" + h + ":" + std::to_string(impl_->http_port) + "/";
}

}  // namespace cargotwin::wenv
