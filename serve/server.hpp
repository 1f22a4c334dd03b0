#pragma once
// `cargotwin serve [SCENARIO] [--host 127.0.0.1] [--port 8080]`: the live twin behind one embedded
// page, over HTTP (cpp-httplib from Debian's libcpp-httplib-dev; no HTTP parsing of our own).
//
// safe by default: loopback unless --host says otherwise (and then a Host header that is not this
// server's own is refused while it listens on loopback, against DNS rebinding); only the routes of
// serve/api.hpp exist; bodies over max_body_bytes, URIs over 8 KiB and headers over 8 KiB are
// refused; a handler that throws answers 500 and the twin goes on; at most max_streams event streams.
// exit status: 0 after SIGINT/SIGTERM, 2 bad input (scenario, host, port), 3 the port cannot be bound.
#include <memory>
#include <string>
#include <vector>

#include "scenarios/cli.hpp"

namespace cargotwin::serve {

struct ServeOptions {
  std::string scenario;       // "" = the built-in default day
  std::string host = "127.0.0.1";
  int port = 8080;            // 0 = any free port (printed)
  double speed = 1;
  double camera_fps = 4;
  std::string camera = "overview";
  std::string size = "640x360";
  bool no_camera = false;
  std::string system;         // a cargo-level plug-in (.so); "" = the built-in cargo logic
  std::vector<std::string> render_clip;  // --render-clip SCENES MP4 (serve/clip.hpp): only that, then exit
  std::string out;            // the session's folder (log.jsonl); "" = out/serve/<scenario>
  // --wenv: a WEnv client drives the robot (docs/WENV.md) on these ports (0 = any free port)
  bool wenv = false;
  int wenv_ws_port = 8091, wenv_http_port = 8090;
  // --system qak:HOST:PORT: an external QAK system (docs/QAK-WIRE.md §7), the twin's contexts on these ports
  int port_basicrobot = 8020, port_productservice = 8111, port_devices = 8128;
  std::vector<std::string> sonar_to;
  std::string profile, mqtt;  // --profile FILE, --mqtt HOST:PORT (docs/PROFILES.md)
};

inline constexpr int max_streams = 8;

class LiveTwin;

// the HTTP server in front of a twin (cpp-httplib); serve_main wires it to the command line
class HttpServer {
 public:
  HttpServer(LiveTwin& twin, const std::string& host);
  ~HttpServer();
  int bind(int port);  // 0 = any free port; the bound port, or -1
  void run();          // serves until stop(), on the calling thread
  void stop();
  bool loopback() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

int serve_main(const ServeOptions& o);
// the `serve` subcommand for scenarios::cli_main
scenarios::ExtraCommand serve_command();

}  // namespace cargotwin::serve
