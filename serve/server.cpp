#include "serve/server.hpp"

#include <optional>
#include <httplib.h>
#include <fcntl.h>
#include <malloc.h>
#include <signal.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <filesystem>
#include <cstdio>
#include <iostream>
#include <thread>

#include "serve/api.hpp"
#include "serve/clip.hpp"
#include "serve/live_twin.hpp"
#include "qakenv/qak_env.hpp"
#include "scenarios/timeline.hpp"
#include "wenv/endpoint.hpp"
#include "wire/net.hpp"
#include "wenv/hold_env.hpp"

namespace cargotwin::serve {

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

bool is_loopback(const std::string& host) { return host == "127.0.0.1" || host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0; }

// the Host header a browser sends to this server when it listens on loopback
bool host_header_ok(const std::string& h, int port) {
  const std::string p = ":" + std::to_string(port);
  for (const char* name : {"127.0.0.1", "localhost", "[::1]"})
    if (h == std::string(name) + p || (port == 80 && h == name)) return true;
  return false;
}

Request to_request(const httplib::Request& r) {
  Request q;
  q.method = r.method;
  q.path = r.path;
  for (const auto& [k, v] : r.params) q.query.emplace(k, v);
  q.content_type = r.get_header_value("Content-Type");
  q.body = r.body;
  return q;
}

void send_headers(const Response& a, httplib::Response& res) {
  res.status = a.status;
  for (const auto& [k, v] : a.headers) res.set_header(k, v);
  res.set_header("Cache-Control", "no-store");
  res.set_header("X-Content-Type-Options", "nosniff");
  res.set_header("Content-Security-Policy", "default-src 'self'; img-src 'self' blob:; style-src 'self'; script-src 'self'; connect-src 'self'");
}

void send(const Response& a, httplib::Response& res) {
  send_headers(a, res);
  res.set_content(a.body, a.content_type.c_str());
}

// a file the twin named (its log, a what-if's clip), streamed in chunks: a log of hours is not
// copied into memory. whole_lines: up to its last newline at the time of the request, so that a
// line being written is not sent half
void send_file(const Response& a, httplib::Response& res) {
  const int fd = ::open(a.file.c_str(), O_RDONLY | O_CLOEXEC);
  struct stat st {};
  if (fd < 0 || fstat(fd, &st) != 0) {
    if (fd >= 0) ::close(fd);
    send(error(404, "the file is not there (yet)", "try again shortly"), res);
    return;
  }
  auto size = static_cast<std::size_t>(st.st_size);
  if (a.whole_lines) {
    char buf[4096];
    std::size_t end = size;
    while (end > 0) {
      const std::size_t from = end > sizeof buf ? end - sizeof buf : 0;
      const ssize_t got = pread(fd, buf, end - from, static_cast<off_t>(from));
      if (got != static_cast<ssize_t>(end - from)) {
        end = 0;
        break;
      }
      const auto* nl = static_cast<const char*>(memrchr(buf, '\n', end - from));
      if (nl) {
        end = from + static_cast<std::size_t>(nl - buf) + 1;
        break;
      }
      end = from;
    }
    size = end;
  }
  send_headers(a, res);
  auto shared = std::make_shared<int>(fd);
  res.set_content_provider(
      size, a.content_type,
      [shared](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
        char buf[64 * 1024];
        const std::size_t n = std::min(length, sizeof buf);
        const ssize_t got = pread(*shared, buf, n, static_cast<off_t>(offset));
        if (got <= 0) return false;
        return sink.write(buf, static_cast<std::size_t>(got));
      },
      [shared](bool) { ::close(*shared); });
}

bool parse_size(const std::string& s, int& w, int& h) {
  char x = 0, extra = 0;
  return std::sscanf(s.c_str(), "%d%c%d%c", &w, &x, &h, &extra) == 3 && (x == 'x' || x == 'X') && w >= 16 && h >= 16 && w <= 1920 &&
         h <= 1080;
}

}  // namespace

struct HttpServer::Impl {
  LiveTwin& twin;
  std::string host;
  bool loopback = true;
  int port = 0;
  std::atomic<int> streams{0};
  std::atomic<bool> stopping{false};
  httplib::Server svr;

  Impl(LiveTwin& t, const std::string& h) : twin(t), host(h), loopback(is_loopback(h)) {
    svr.set_payload_max_length(max_body_bytes);
    svr.set_read_timeout(5, 0);
    svr.set_write_timeout(5, 0);
    svr.set_keep_alive_max_count(100);
    svr.new_task_queue = [] { return new httplib::ThreadPool(max_streams + 8); };
    svr.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
      std::string what = "unknown";
      try {
        std::rethrow_exception(ep);
      } catch (const std::exception& e) {
        what = e.what();
      } catch (...) {
      }
      send(error(500, "internal error: " + what, "the twin goes on; report this"), res);
    });
    // errors httplib finds itself (413 over the body limit, 400 malformed, 414 URI too long): JSON like ours
    svr.set_error_handler([](const httplib::Request&, httplib::Response& res) {
      if (!res.body.empty()) return;
      const int st = res.status;
      send(error(st, st == 413 ? "the request is too large" : "the request was refused (HTTP " + std::to_string(st) + ")",
                 st == 413 ? "a body of at most " + std::to_string(max_body_bytes) + " bytes" : "see GET / for the page"),
           res);
    });
    auto handler = [this](const httplib::Request& req, httplib::Response& res) { on_request(req, res); };
    svr.Get(".*", handler);
    svr.Post(".*", handler);
    svr.Put(".*", handler);
    svr.Delete(".*", handler);
    svr.Patch(".*", handler);
    svr.Options(".*", handler);
  }

  void on_request(const httplib::Request& req, httplib::Response& res) {
    if (loopback && !host_header_ok(req.get_header_value("Host"), port)) {
      send(error(421, "Host \"" + req.get_header_value("Host").substr(0, 60) + "\" is not this server",
                 "127.0.0.1:" + std::to_string(port) + " or localhost:" + std::to_string(port)),
           res);
      return;
    }
    const Response a = handle(to_request(req), twin);
    if (!a.file.empty()) {
      send_file(a, res);
      return;
    }
    if (!a.event_stream) {
      send(a, res);
      return;
    }
    if (streams.fetch_add(1) >= max_streams) {
      streams.fetch_sub(1);
      send(error(503, "too many open event streams", "at most " + std::to_string(max_streams) + " pages at once"), res);
      return;
    }
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Content-Type-Options", "nosniff");
    struct Cursor {
      std::uint64_t seq = 0, generation = 0;
    };
    auto cur = std::make_shared<Cursor>();
    res.set_chunked_content_provider(
        "text/event-stream",
        [this, cur](std::size_t, httplib::DataSink& sink) {
          if (twin.stopping() || stopping) return false;
          const auto ev = twin.next_event(cur->seq, cur->generation, 10.0);
          if (!ev) {
            const std::string ping = ": ping\n\n";
            return sink.write(ping.data(), ping.size());
          }
          cur->seq = ev->seq;
          cur->generation = ev->generation;
          const std::string text = "event: " + ev->name + "\nid: " + std::to_string(ev->seq) + "\ndata: " + ev->data + "\n\n";
          return sink.write(text.data(), text.size());
        },
        [this](bool) { streams.fetch_sub(1); });
  }
};

HttpServer::HttpServer(LiveTwin& twin, const std::string& host) : impl_(std::make_unique<Impl>(twin, host)) {}
HttpServer::~HttpServer() { stop(); }
bool HttpServer::loopback() const { return impl_->loopback; }

int HttpServer::bind(int port) {
  if (port == 0) {
    impl_->port = impl_->svr.bind_to_any_port(impl_->host);
    return impl_->port;
  }
  if (!impl_->svr.bind_to_port(impl_->host, port)) return -1;
  impl_->port = port;
  return port;
}

void HttpServer::run() { impl_->svr.listen_after_bind(); }

void HttpServer::stop() {
  impl_->stopping = true;
  impl_->svr.stop();
}

int serve_main(const ServeOptions& o) {
  if (!o.render_clip.empty()) return render_clip(o.render_clip.at(0), o.render_clip.at(1));
  // a session runs for hours: with glibc's defaults its RSS kept climbing while the heap in use
  // stayed flat (measured, tests/serve/soak.py): every HTTP thread got an arena of its own, and
  // the ~120 kB state copies made each published snapshot and each request kept freed memory in
  // them. Blocks from 64 kB go to mmap and back to the system when freed; two arenas in all
  mallopt(M_MMAP_THRESHOLD, 64 * 1024);
  mallopt(M_ARENA_MAX, 2);
  scenarios::ScenarioDef sc;
  try {
    sc = o.scenario.empty() ? scenarios::default_scenario() : scenarios::load_scenario_file(o.scenario);
  } catch (const hold::InputError& e) {
    std::cerr << "cargotwin: invalid input: " << e.what() << "\n";
    return 2;
  }
  if (std::find(allowed_speeds().begin(), allowed_speeds().end(), o.speed) == allowed_speeds().end()) {
    std::cerr << "cargotwin: invalid input: --speed " << o.speed << "; allowed: 0, 1, 5, 20\n";
    return 2;
  }
  if (o.port < 0 || o.port > 65535) {
    std::cerr << "cargotwin: invalid input: --port " << o.port << "; allowed: 0 (any free port) to 65535\n";
    return 2;
  }
  LiveOptions lo;
  lo.speed = o.speed;
  lo.camera_fps = o.no_camera ? 0 : o.camera_fps;
  if (o.no_camera) lo.render_backend = render::Backend::null;
  if (!parse_size(o.size, lo.camera_width, lo.camera_height)) {
    std::cerr << "cargotwin: invalid input: --size '" << o.size << "'; allowed: WxH from 16x16 to 1920x1080\n";
    return 2;
  }
  if (!(o.camera_fps > 0 && o.camera_fps <= 30)) {
    std::cerr << "cargotwin: invalid input: --camera-fps " << o.camera_fps << "; allowed: (0, 30]\n";
    return 2;
  }
  if (const auto cam = render::camera_from(o.camera)) {
    lo.camera = *cam;
  } else {
    std::cerr << "cargotwin: invalid input: --camera '" << o.camera << "'; allowed: overview, top, follow\n";
    return 2;
  }

  lo.system_path = o.system;
  // --system qak:HOST:PORT (or the scenario's "system"): the wire's environment, in every run the
  // twin builds (a reset's too: the connections and basicrobot24's owner outlive a reset)
  std::unique_ptr<qakenv::QakEnvironment> qak;
  {
    qakenv::QakConfig qc;
    std::string why;
    bool on = false;
    if (const std::string e = qakenv::configure(sc.raw, sc.file, {o.system, o.profile, o.mqtt}, qc, on); !e.empty()) {
      std::cerr << "cargotwin: invalid input: " << e << "\n";
      return 2;
    }
    if (on) {
      if (o.wenv) {
        std::cerr << "cargotwin: invalid input: --wenv and a qak system exclude each other (both drive the robot)\n";
        return 2;
      }
      qc.listen_host = o.host;
      qc.port_basicrobot = o.port_basicrobot;
      qc.port_productservice = o.port_productservice;
      qc.port_devices = o.port_devices;
      // the wire's entries go to the session's log.jsonl at every publish (LiveOptions::outer_log),
      // so what the environment keeps stays bounded
      qc.keep_log = true;
      // what the wire cannot show: a trigger on it would never fire (refused), an expectation on it is
      // judged blind (a warning), as for `run --system qak:`
      const auto blind = scenarios::blind_uses(sc, qakenv::bus_ids(qc));
      for (const auto& t : blind.triggers)
        std::cerr << "cargotwin: invalid input: " << sc.file << ": " << t << " with a qak system; allowed: \"at\", a message that crosses the wire "
                  << "(docs/QAK-WIRE.md §7) or a physical event (container_stored)\n";
      if (!blind.triggers.empty()) return 2;
      for (const auto& e : blind.expectations) std::cerr << "cargotwin: warning: " << sc.file << ": " << e << " (a qak system)\n";
      for (const auto& s : o.sonar_to) {
        const auto hp = qakenv::parse_host_port(s, why);
        if (!hp) {
          std::cerr << "cargotwin: invalid input: --sonar-to " << s << ": " << why << "\n";
          return 2;
        }
        qc.sonar_to.push_back(*hp);
      }
      try {
        qak = std::make_unique<qakenv::QakEnvironment>(qc);
      } catch (const wire::NetError& e) {
        std::cerr << "cargotwin serve: " << e.what() << "\n";
        return 3;
      }
      for (const auto& [name, p] : qak->listening()) std::printf("cargotwin: qak: listening %s %s:%d\n", name.c_str(), qc.listen_host.c_str(), p);
      std::fflush(stdout);
      lo.system_path.clear();
      qakenv::QakEnvironment* env = qak.get();
      lo.run_options.system_factory = [env](const hold::HoldWorld& w) { return env->make_system(w); };
      lo.run_options.wheel_controller = [env](const hold::HoldWorld& w) { return env->make_controller(w); };
      lo.outer_log = [env] {
        std::vector<std::string> lines;
        for (auto& [t, j] : env->take_events()) lines.push_back(j.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace));
        return lines;
      };
    }
  }
  lo.out_dir = o.out;
  {
    // the what-ifs' clips are rendered by this program, exec'd afresh (serve/clip.hpp)
    std::error_code ec;
    lo.clip_program = std::filesystem::read_symlink("/proc/self/exe", ec).string();
  }
  // --wenv: the WEnv executor in place of the cargo logic, in every run the twin builds (a reset too)
  auto link = std::make_shared<wenv::Link>();
  if (o.wenv) lo.run_options.wheel_controller = [link](const hold::HoldWorld& w) { return wenv::make_hold_executor(link, w); };
  std::optional<LiveTwin> live;
  try {
    live.emplace(sc, lo);
  } catch (const std::runtime_error& e) {
    // a system library that cannot be loaded or refuses its configuration
    std::cerr << "cargotwin: invalid input: " << e.what() << "\n";
    return 2;
  }
  LiveTwin& twin = *live;
  HttpServer server(twin, o.host);
  const int port = server.bind(o.port);
  if (port < 0) {
    std::cerr << "cargotwin serve: cannot listen on " << o.host << ":" << o.port << " (in use, or not an address of this machine)\n";
    return 3;
  }
  std::unique_ptr<wenv::Endpoint> wenv_ep;
  if (o.wenv) {
    wenv::EndpointOptions eo;
    eo.host = o.host;
    eo.ws_port = o.wenv_ws_port;
    eo.http_port = o.wenv_http_port;
    eo.page_url = "http://" + (o.host.find(':') != std::string::npos ? "[" + o.host + "]" : o.host) + ":" + std::to_string(port) + "/";
    wenv_ep = std::make_unique<wenv::Endpoint>(link, eo);
    try {
      wenv_ep->start();
    } catch (const std::runtime_error& e) {
      std::cerr << "cargotwin serve: " << e.what() << "\n";
      return 3;
    }
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);

  twin.start();
  std::thread http([&] { server.run(); });
  const std::string shown = o.host.find(':') != std::string::npos ? "[" + o.host + "]" : o.host;
  std::printf("cargotwin serve: %s on http://%s:%d/ (speed %g; Ctrl-C stops)\n", sc.name.c_str(), shown.c_str(), port, o.speed);
  if (wenv_ep) std::printf("cargotwin serve: WEnv endpoint on %s\n", wenv_ep->describe().c_str());
  if (!server.loopback()) std::printf("cargotwin serve: warning: listening on %s, not loopback: anyone who can reach it can drive the twin\n", o.host.c_str());
  std::fflush(stdout);
  while (!g_stop) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  twin.stop();
  if (wenv_ep) wenv_ep->stop();  // after the twin: its executor no longer answers through the link
  server.stop();
  http.join();
  std::printf("cargotwin serve: stopped\n");
  return 0;
}

scenarios::ExtraCommand serve_command() {
  auto o = std::make_shared<ServeOptions>();
  scenarios::ExtraCommand c;
  c.add = [o](CLI::App& app) {
    auto* s = app.add_subcommand("serve", "run the twin in scaled real time behind a live web page (the hold, the sonar, the log, the camera; controls)");
    s->add_option("scenario", o->scenario, "scenario file (.json; without it: the built-in default day)");
    s->add_option("--host", o->host, "address to listen on (default 127.0.0.1: this machine only)");
    s->add_option("--port", o->port, "TCP port (default 8080; 0 = any free port, printed)");
    s->add_option("--speed", o->speed, "initial speed: 0 (paused), 1, 5 or 20 (default 1)");
    s->add_option("--camera", o->camera, "overview | top | follow (default overview)");
    s->add_option("--camera-fps", o->camera_fps, "camera frames per wall second (default 4)");
    s->add_option("--size", o->size, "camera picture size WxH (default 640x360)");
    s->add_flag("--no-camera", o->no_camera, "no rendered camera view");
    s->add_option("--render-clip", o->render_clip, "SCENES.jsonl CLIP.mp4: render a what-if's clip (run by serve itself)")->expected(2)->group("");
    s->add_option("--out", o->out, "the session's folder: log.jsonl, the whole message log (default out/serve/<scenario>)");
    s->add_option("--system", o->system, "a cargo-level plug-in (.so, sim/system_c.h), or qak:HOST:PORT (an external QAK system, docs/QAK-WIRE.md), instead of the built-in cargo logic");
    s->add_option("--port-basicrobot", o->port_basicrobot, "with a qak: system: the basicrobot24 context's port (default 8020; 0 = any, printed)")->check(CLI::Range(0, 65535));
    s->add_option("--port-productservice", o->port_productservice, "with a qak: system: the productservice context's port (default 8111; 0 = any, printed)")->check(CLI::Range(0, 65535));
    s->add_option("--port-devices", o->port_devices, "with a qak: system: the sonar+LED context's port (default 8128; 0 = any, printed)")->check(CLI::Range(0, 65535));
    s->add_option("--profile", o->profile, "with a qak: system: the system's profile (docs/PROFILES.md): its names on the wire");
    s->add_option("--mqtt", o->mqtt, "with a qak: system: an MQTT broker HOST:PORT for the events (default: the profile's)");
    s->add_option("--sonar-to", o->sonar_to, "with a qak: system: one more context HOST:PORT the sonar's events go to (repeatable)");
    s->add_flag("--wenv", o->wenv, "a WEnv client drives the robot instead of the cargo logic (docs/WENV.md)");
    s->add_option("--wenv-ws-port", o->wenv_ws_port, "WEnv WebSocket port (default 8091; 0 = any free port, printed)")->check(CLI::Range(0, 65535));
    s->add_option("--wenv-http-port", o->wenv_http_port, "WEnv HTTP port (default 8090; 0 = any free port, printed)")->check(CLI::Range(0, 65535));
    return s;
  };
  c.run = [o] { return serve_main(*o); };
  return c;
}

}  // namespace cargotwin::serve
