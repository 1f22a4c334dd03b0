// The twin's side of a system profile without physics: the test actor's request and the judging of
// the system's replies through a profile (qakenv/forms.hpp), the LED's dispatches, the declared
// contexts the twin stands in for (and that it accepts TCP there and logs the line), and how the
// scenario's keys and the command line combine (qakenv::configure).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>
#include <thread>

#include "qakenv/forms.hpp"
#include "qakenv/qak_env.hpp"

using namespace cargotwin;
using qakenv::BusReply;

namespace {

const std::string k_profiles = std::string(CARGOTWIN_SOURCE_DIR) + "/scenarios/profiles/";

wire::QakMsg line(const std::string& text) {
  auto p = wire::parse_line(text);
  REQUIRE(std::holds_alternative<wire::QakMsg>(p));
  return std::get<wire::QakMsg>(p);
}

BusReply judged(const wire::Profile& p, const std::string& text) {
  auto r = qakenv::judge_load_reply(p, line(text));
  if (auto* why = std::get_if<std::string>(&r)) FAIL("not judged a reply: " << *why);
  return std::get<BusReply>(r);
}
std::string refused_why(const wire::Profile& p, const std::string& text) {
  auto r = qakenv::judge_load_reply(p, line(text));
  REQUIRE(std::holds_alternative<std::string>(r));
  return std::get<std::string>(r);
}

int free_port() {
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t n = sizeof a;
  ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &n);
  ::close(s);
  return ntohs(a.sin_port);
}

}  // namespace

TEST_CASE("the test actor's load request in the profile's name and payload", "[qakenv][profile]") {
  const auto def = wire::default_profile();
  const auto renamed = wire::load_profile_file(k_profiles + "renamed.json");
  auto c = qakenv::load_request_content(def, "product(17)");
  REQUIRE(std::holds_alternative<wire::Term>(c));
  CHECK(wire::print(std::get<wire::Term>(c)) == "product(17)");
  c = qakenv::load_request_content(renamed, "product(17)");
  REQUIRE(std::holds_alternative<wire::Term>(c));
  CHECK(wire::print(std::get<wire::Term>(c)) == "loadreq(17)");
  CHECK(renamed.load_request.name == "loadreq");
  CHECK(renamed.actor == "holdmanager");
  // what the bus's client writes that is not product(PID) is not sent
  CHECK(std::holds_alternative<std::string>(qakenv::load_request_content(renamed, "item(17)")));
  CHECK(std::holds_alternative<std::string>(qakenv::load_request_content(renamed, "product(17")));
}

TEST_CASE("replies judged through the renamed profile: canonical on the bus", "[qakenv][profile]") {
  const auto p = wire::load_profile_file(k_profiles + "renamed.json");
  CHECK(judged(p, "msg(accepted,reply,holdmanager,testactor,accepted(slot1),3)") == BusReply{"loadedProduct", "slot(SLOT1)"});
  CHECK(judged(p, "msg(accepted,reply,holdmanager,testactor,accepted(slot4),3)") == BusReply{"loadedProduct", "slot(SLOT4)"});
  // the refusal mapping: each team word onto the scenario format's reason
  CHECK(judged(p, "msg(refused,reply,holdmanager,testactor,refused(tooheavy),4)") == BusReply{"loadRefused", "refused(overweight)"});
  CHECK(judged(p, "msg(refused,reply,holdmanager,testactor,refused(full),4)") == BusReply{"loadRefused", "refused(hold_full)"});
  CHECK(judged(p, "msg(refused,reply,holdmanager,testactor,refused(noproduct),4)") == BusReply{"loadRefused", "refused(unknown_product)"});
  CHECK(judged(p, "msg(refused,reply,holdmanager,testactor,refused(noservice),4)") ==
        BusReply{"loadRefused", "refused(productservice_unavailable)"});
  // the reply's name around the payload is read too
  CHECK(judged(p, "msg(accepted,reply,holdmanager,testactor,accepted(accepted(slot2)),5)") == BusReply{"loadedProduct", "slot(SLOT2)"});

  // the canonical spellings are not the team's: a renamed slot or reason in its canonical form is refused
  CHECK_THAT(refused_why(p, "msg(accepted,reply,holdmanager,testactor,accepted(SLOT1),3)"), Catch::Contains("not one of the profile's spellings"));
  CHECK_THAT(refused_why(p, "msg(refused,reply,holdmanager,testactor,refused(overweight),3)"), Catch::Contains("not mapped"));
  CHECK_THAT(refused_why(p, "msg(refused,reply,holdmanager,testactor,refused(toolight),3)"), Catch::Contains("not mapped"));
  // the built-in names are not this team's
  CHECK_THAT(refused_why(p, "msg(loadedProduct,reply,holdmanager,testactor,slot(SLOT1),3)"), Catch::Contains("neither accepted nor refused"));
  CHECK_THAT(refused_why(p, "msg(accepted,reply,holdmanager,testactor,slot(slot1),3)"), Catch::Contains("not of the form accepted(SLOT)"));
  // only replies end a request
  CHECK_THAT(refused_why(p, "msg(accepted,dispatch,holdmanager,testactor,accepted(slot1),3)"), Catch::Contains("the dispatch accepted is dropped"));
}

TEST_CASE("replies judged through the default profile: the built-in names", "[qakenv][profile]") {
  const auto p = wire::load_profile_file(k_profiles + "default.json");
  CHECK(judged(p, "msg(loadedProduct,reply,cargoservice,testactor,slot(SLOT1),3)") == BusReply{"loadedProduct", "slot(SLOT1)"});
  CHECK(judged(p, "msg(loadedProduct,reply,cargoservice,testactor,loadedProduct(slot(SLOT3)),3)") == BusReply{"loadedProduct", "slot(SLOT3)"});
  CHECK(judged(p, "msg(loadRefused,reply,cargoservice,testactor,refused(hold_full),3)") == BusReply{"loadRefused", "refused(hold_full)"});
  CHECK_THAT(refused_why(p, "msg(loadRefused,reply,cargoservice,testactor,refused(tooheavy),3)"), Catch::Contains("not mapped"));
  CHECK_THAT(refused_why(p, "msg(loadedProduct,reply,cargoservice,testactor,place(SLOT1),3)"), Catch::Contains("not of the form slot(SLOT)"));
}

TEST_CASE("the LED's dispatches in the profile's names", "[qakenv][profile]") {
  const auto p = wire::load_profile_file(k_profiles + "renamed.json");
  auto c = qakenv::led_command(p, line("msg(lighton,dispatch,holdmanager,warninglight,light(1),1)"));
  REQUIRE(std::holds_alternative<wire::LedCmd>(c));
  CHECK(std::get<wire::LedCmd>(c) == wire::LedCmd::on);
  c = qakenv::led_command(p, line("msg(lightblink,dispatch,holdmanager,warninglight,light(2),1)"));
  REQUIRE(std::holds_alternative<wire::LedCmd>(c));
  CHECK(std::get<wire::LedCmd>(c) == wire::LedCmd::blink);
  // the built-in form, a wrong payload for the name, another receiver, a request: none
  for (const char* bad : {"msg(led,dispatch,holdmanager,warninglight,led(on),1)", "msg(lighton,dispatch,holdmanager,warninglight,light(0),1)",
                          "msg(lighton,dispatch,holdmanager,led,light(1),1)", "msg(lighton,request,holdmanager,warninglight,light(1),1)"}) {
    auto r = qakenv::led_command(p, line(bad));
    REQUIRE(std::holds_alternative<std::string>(r));
    CHECK_THAT(std::get<std::string>(r), Catch::Contains("lighton: light(1), lightoff: light(0), lightblink: light(2)"));
  }
  const auto d = wire::default_profile();
  c = qakenv::led_command(d, line("msg(led,dispatch,cargoservice,led,led(off),1)"));
  REQUIRE(std::holds_alternative<wire::LedCmd>(c));
  CHECK(std::get<wire::LedCmd>(c) == wire::LedCmd::off);
}

TEST_CASE("the declared contexts the twin stands in for", "[qakenv][profile]") {
  auto p = wire::default_profile();
  p.contexts = {{"localhost", 8129}, {"localhost", 8000}, {"gui.local", 8129}, {"localhost", 8020}, {"otherhost", 8200}};
  const auto s = qakenv::standin_contexts(p, {"127.0.0.1", 8000}, {8020, 8111, 8128});
  // the system's own context (its port), a port the twin already listens on, a port twice: out
  REQUIRE(s.size() == 2);
  CHECK(s[0] == wire::Endpoint{"localhost", 8129});
  CHECK(s[1] == wire::Endpoint{"otherhost", 8200});
  const auto renamed = wire::load_profile_file(k_profiles + "renamed.json");
  CHECK(qakenv::standin_contexts(renamed, renamed.cargoservice, {8020, 8111, 8128}) == std::vector<wire::Endpoint>{{"localhost", 8129}});
  CHECK(qakenv::standin_contexts(wire::default_profile(), {"localhost", 8000}, {8020, 8111, 8128}).empty());
}

TEST_CASE("a stand-in context accepts TCP and its lines are wire entries of that context", "[qakenv][profile]") {
  qakenv::QakConfig cfg;
  cfg.system = {"127.0.0.1", free_port()};  // nobody there: the test actor keeps retrying
  cfg.port_basicrobot = cfg.port_productservice = cfg.port_devices = 0;
  const int standin = free_port();
  cfg.profile.contexts = {{"localhost", standin}};
  qakenv::QakEnvironment env(cfg);
  const auto l = env.listening();
  REQUIRE(l.size() == 4);
  const std::string name = "context localhost:" + std::to_string(standin);
  CHECK(l[3] == std::make_pair(name, standin));

  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(standin));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  const std::string probe = "msg(hello,dispatch,gui,guiactor,hello(1),1)\n";
  REQUIRE(::write(s, probe.data(), probe.size()) == static_cast<ssize_t>(probe.size()));
  bool seen = false;
  for (int i = 0; i < 100 && !seen; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    for (const auto& [t, j] : env.take_events())
      if (j["event"] == "wire_in" && j["context"] == name && j["line"] == "msg(hello,dispatch,gui,guiactor,hello(1),1)") seen = true;
  }
  ::close(s);
  CHECK(seen);
}

TEST_CASE("the scenario's system keys and the command line, combined", "[qakenv][profile]") {
  const std::string dir = std::string(CARGOTWIN_BINARY_DIR) + "/qakenv-configure";
  std::system(("mkdir -p " + dir).c_str());
  std::ofstream(dir + "/team.json") << R"({"name": "team", "cargoservice": {"context": "teamhost:8300", "actor": "holdmanager"},
                                           "mqtt": {"broker": "brokerhost:1883", "topic": "team/events"}})";
  const std::string scen = dir + "/scenario.json";
  bool on = false;
  {
    // the profile, relative to the scenario: its context, actor and broker
    qakenv::QakConfig cfg;
    CHECK(qakenv::configure(nlohmann::json::parse(R"({"system": {"profile": "team.json"}})"), scen, {}, cfg, on) == "");
    CHECK(on);
    CHECK(cfg.system == wire::Endpoint{"teamhost", 8300});
    CHECK(cfg.profile.actor == "holdmanager");
    REQUIRE(cfg.mqtt);
    CHECK(*cfg.mqtt == wire::Endpoint{"brokerhost", 1883});
    CHECK(cfg.mqtt_topic == "team/events");
  }
  {
    // the scenario's qak and cargoservice over the profile's, the command line over both
    qakenv::QakConfig cfg;
    CHECK(qakenv::configure(nlohmann::json::parse(R"({"system": {"qak": "h:9000", "cargoservice": "cs", "profile": "team.json"}})"), scen,
                            {"qak:127.0.0.1:9100", "", "127.0.0.1:1900"}, cfg, on) == "");
    CHECK(cfg.system == wire::Endpoint{"127.0.0.1", 9100});
    CHECK(cfg.profile.actor == "cs");
    CHECK(*cfg.mqtt == wire::Endpoint{"127.0.0.1", 1900});
  }
  {
    // --profile alone names a qak system
    qakenv::QakConfig cfg;
    CHECK(qakenv::configure(nlohmann::json::object(), scen, {"", dir + "/team.json", ""}, cfg, on) == "");
    CHECK(on);
    CHECK(cfg.system.port == 8300);
  }
  {
    qakenv::QakConfig cfg;
    CHECK(qakenv::configure(nlohmann::json::object(), scen, {}, cfg, on) == "");
    CHECK_FALSE(on);
    CHECK_FALSE(cfg.mqtt);
    CHECK_THAT(qakenv::configure(nlohmann::json::object(), scen, {"", "", "127.0.0.1:1883"}, cfg, on), Catch::Contains("MQTT is for a qak system"));
    CHECK_THAT(qakenv::configure(nlohmann::json::object(), scen, {"", dir + "/none.json", ""}, cfg, on),
               Catch::Contains("--profile: ") && Catch::Contains("no such file"));
    CHECK_THAT(qakenv::configure(nlohmann::json::parse(R"({"system": {"qak": "h:1", "profile": "none.json"}})"), scen, {}, cfg, on),
               Catch::Contains("/system/profile: ") && Catch::Contains("no such file"));
    CHECK_THAT(qakenv::configure(nlohmann::json::parse(R"({"system": {"qak": "h:1"}})"), scen, {"qak:h", "", ""}, cfg, on),
               Catch::Contains("--system qak:h: "));
    CHECK_THAT(qakenv::configure(nlohmann::json::parse(R"({"system": {"qak": "h:1"}})"), scen, {"", "", "broker"}, cfg, on),
               Catch::Contains("--mqtt broker: "));
  }
}
