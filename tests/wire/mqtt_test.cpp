// wire/mqtt.hpp against a real broker: Debian's mosquitto, started here on a free loopback port with
// a generated configuration. Without mosquitto the test warns, and fails when env CI is set.
#include <catch2/catch.hpp>

#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <thread>

#include "tests/tool_required.hpp"
#include "wire/mqtt.hpp"
#include "wire/qak.hpp"

using namespace cargotwin::wire;
namespace fs = std::filesystem;

namespace {

std::string mosquitto_path() {
  for (const char* p : {"/usr/sbin/mosquitto", "/usr/local/sbin/mosquitto", "/usr/bin/mosquitto"})
    if (::access(p, X_OK) == 0) return p;
  return "";
}

int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t n = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  ::close(fd);
  return ntohs(a.sin_port);
}

// a mosquitto process for the test's lifetime
struct Broker {
  pid_t pid = -1;
  int port = 0;
  fs::path dir;
  explicit Broker(const std::string& exe, int on_port = 0) {
    port = on_port ? on_port : free_port();
    dir = fs::temp_directory_path() / ("mqtt-test-" + std::to_string(::getpid()) + "-" + std::to_string(port));
    fs::create_directories(dir);
    std::ofstream(dir / "mosquitto.conf") << "listener " << port << " 127.0.0.1\nallow_anonymous true\npersistence false\n";
    pid = ::fork();
    if (pid == 0) {
      const std::string conf = (dir / "mosquitto.conf").string();
      std::freopen("/dev/null", "w", stdout);
      std::freopen((dir / "broker.log").c_str(), "w", stderr);
      ::execl(exe.c_str(), exe.c_str(), "-c", conf.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
  }
  ~Broker() {
    if (pid > 0) {
      ::kill(pid, SIGTERM);
      ::waitpid(pid, nullptr, 0);
    }
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

template <class F>
bool eventually(F f, double seconds = 10) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (f()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return f();
}

}  // namespace

TEST_CASE("MQTT: event lines published on a topic reach a subscriber, in order, through a real mosquitto") {
  const std::string exe = mosquitto_path();
  if (exe.empty()) {
    cargotwin::testing::tool_missing("mosquitto (the MQTT broker) is not installed; scripts/setup.sh --tests installs it");
    return;
  }
  Broker broker(exe);
  const std::string topic = "unibo/qak/events";
  Mqtt sub("127.0.0.1", broker.port, "test-sub", {topic});
  REQUIRE(eventually([&] { return sub.subscribed(); }));
  Mqtt pub("127.0.0.1", broker.port, "test-pub", {});
  REQUIRE(eventually([&] { return pub.connected(); }));

  const std::vector<std::string> lines = {
      "msg(sonardata,event,sonar,none,distance(12),1)",
      "msg(alarm,event,cargorobot,none,alarm(out_of_range),2)",
      "msg(slot_changed,event,cargoservice,none,slot_changed(SLOT1,reserved),3)",
  };
  for (const auto& l : lines) REQUIRE(pub.publish(topic, l));
  // another topic is not delivered
  REQUIRE(pub.publish("other/topic", "msg(noise,event,x,none,noise(1),9)"));
  std::vector<MqttReceived> got;
  REQUIRE(eventually([&] {
    for (auto& r : sub.drain()) got.push_back(r);
    return got.size() >= lines.size();
  }));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  for (auto& r : sub.drain()) got.push_back(r);
  REQUIRE(got.size() == lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i) {
    CHECK(got[i].topic == topic);
    CHECK(got[i].line == lines[i]);
    // each is a wire line the codec reads back
    CHECK(std::holds_alternative<QakMsg>(parse_line(got[i].line)));
  }
  // the subscriber also sees what it publishes itself (a QAK context drops its own events by sender)
  REQUIRE(sub.publish(topic, "msg(mine,event,me,none,mine(1),1)"));
  REQUIRE(eventually([&] {
    for (auto& r : sub.drain()) got.push_back(r);
    return got.size() == lines.size() + 1;
  }));
  CHECK(got.back().line == "msg(mine,event,me,none,mine(1),1)");
}

TEST_CASE("MQTT: a broker that goes away and comes back: the client reconnects and subscribes again") {
  const std::string exe = mosquitto_path();
  if (exe.empty()) {
    cargotwin::testing::tool_missing("mosquitto (the MQTT broker) is not installed; scripts/setup.sh --tests installs it");
    return;
  }
  auto broker = std::make_unique<Broker>(exe);
  const int port = broker->port;
  Mqtt sub("127.0.0.1", port, "test-re-sub", {"t/x"});
  REQUIRE(eventually([&] { return sub.subscribed(); }));
  broker.reset();  // gone
  REQUIRE(eventually([&] { return !sub.connected(); }));
  bool lost = false;
  for (const auto& n : sub.take_notes()) lost = lost || n.find("lost the MQTT broker") != std::string::npos;
  CHECK(lost);
  broker = std::make_unique<Broker>(exe, port);  // back, on the same port, without the old subscription
  REQUIRE(eventually([&] { return sub.subscribed(); }, 15));
  Mqtt pub("127.0.0.1", port, "test-re-pub", {});
  REQUIRE(eventually([&] { return pub.connected(); }));
  REQUIRE(pub.publish("t/x", "msg(a,event,b,none,c(1),1)"));
  std::vector<MqttReceived> got;
  REQUIRE(eventually([&] {
    for (auto& r : sub.drain()) got.push_back(r);
    return !got.empty();
  }));
  CHECK(got[0].line == "msg(a,event,b,none,c(1),1)");
}
