// wire_basicrobot_demo: a standalone TCP context serving basicrobot24's logic (wire::BasicRobot24)
// over a timed fake motion (tests/wire/fake_motion.hpp), for the second, independent client
// (tests/wire/basicrobot_client.py). Not the twin: no physics; the physical robot is plugged in by
// the scenario runner (docs/QAK-WIRE.md, "what is implemented").
//
// usage: wire_basicrobot_demo [--host H] [--port P] [--seconds S] [--map ROW,ROW,...]
//   prints "listening on H:PORT" on stdout once it accepts connections (port 0: a free one), then
//   serves until stdin closes, SIGTERM/SIGINT, or S seconds (default 120) have passed.
//   stderr: one line per wire_error / note, and every line in and out (the conversation).
// map: 6 columns x 5 rows, an obstacle at (3,1), or --map's rows (a layout's map: X an obstacle,
// anything else free; the reference system's test uses tf25's); the robot starts at (0,0) facing
// DOWN; a turn takes 0.3 s, a cell the engage's step time.
#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include "tests/wire/fake_motion.hpp"
#include "wire/basicrobot24.hpp"
#include "wire/context.hpp"
#include "wire/net.hpp"

using namespace cargotwin;
using namespace cargotwin::wire;

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  std::string host = "127.0.0.1";
  int port = 0;
  double seconds = 120;
  std::vector<std::string> rows;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 < argc && a == "--host") host = argv[++i];
    else if (i + 1 < argc && a == "--port") port = std::atoi(argv[++i]);
    else if (i + 1 < argc && a == "--seconds") seconds = std::atof(argv[++i]);
    else if (i + 1 < argc && a == "--map") {
      std::string m = argv[++i], row;
      for (std::size_t k = 0; k <= m.size(); ++k)
        if (k == m.size() || m[k] == ',') rows.push_back(row), row.clear();
        else row += m[k];
    }
    else {
      std::cerr << "wire_basicrobot_demo: unknown argument '" << a << "'; usage: wire_basicrobot_demo [--host H] [--port P] [--seconds S] [--map ROW,ROW,...]\n";
      return 2;
    }
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);

  Net net;
  int li = 0;
  try {
    li = net.listen(host, port, "basicrobot24");
  } catch (const NetError& e) {
    std::cerr << "wire_basicrobot_demo: " << e.what() << "\n";
    return 2;
  }
  robot::GridMap map = testing::make_map(6, 5, {{3, 1}});
  if (!rows.empty()) {
    std::vector<robot::GridCell> obstacles;
    for (std::size_t y = 0; y < rows.size(); ++y) {
      if (rows[y].size() != rows[0].size() || rows[0].empty()) {
        std::cerr << "wire_basicrobot_demo: --map: row " << y << " has " << rows[y].size() << " cells, row 0 has " << rows[0].size()
                  << "; every row must have the same number (> 0)\n";
        return 2;
      }
      for (std::size_t x = 0; x < rows[y].size(); ++x)
        if (rows[y][x] == 'X') obstacles.push_back({static_cast<int>(x), static_cast<int>(y)});
    }
    map = testing::make_map(static_cast<int>(rows[0].size()), static_cast<int>(rows.size()), obstacles);
  }
  testing::FakeMotion motion(map);
  BasicRobot24 br(motion);
  const ContextActors ctx("ctxbasicrobot", {"basicrobot"});
  std::cout << "listening on " << host << ":" << net.port(li) << std::endl;

  const auto t0 = std::chrono::steady_clock::now();
  auto now_s = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  auto emit = [&](Output& out) {
    for (const auto& r : out.replies) net.send(r.conn, print(r.msg));
    for (const auto& n : out.notes) std::cerr << "demo: wire_error conn " << n.conn << " " << to_string(n.kind) << ": " << n.text << "\n";
    out = {};
  };
  bool stdin_open = true;
  while (!g_stop.load() && now_s() < seconds) {
    net.wait(std::chrono::milliseconds(5));
    Output out;
    for (const auto& in : net.drain()) {
      if (in.kind == InboundKind::bad_line) {
        std::cerr << "demo: wire_error conn " << in.conn << " " << to_string(in.error.kind) << " at column " << in.error.column << ": " << in.error.reason << "\n";
      } else if (in.kind == InboundKind::message) {
        const Routed r = ctx.route(*in.msg);
        if (r.route == Route::unknown_receiver) std::cerr << "demo: wire_error conn " << in.conn << " unknown_receiver: " << r.reason << "\n";
        else br.handle(*in.msg, in.conn, out);
      } else {
        std::cerr << "demo: " << to_string(in.kind) << " conn " << in.conn << ": " << in.reason << "\n";
      }
    }
    if (auto end = motion.advance(now_s())) br.motion_ended(*end, out);
    emit(out);
    for (const auto& rec : net.take_records())
      std::cerr << "demo: " << (rec.dir == Direction::in ? "in  " : "out ") << "conn " << rec.conn << " " << rec.line << "\n";
    // stdin closed: the test that started us is done
    if (stdin_open) {
      pollfd p{0, POLLIN, 0};
      if (::poll(&p, 1, 0) > 0) {
        char b[256];
        if (::read(0, b, sizeof b) <= 0) stdin_open = false, g_stop.store(true);
      }
    }
  }
  net.stop();
  return 0;
}
