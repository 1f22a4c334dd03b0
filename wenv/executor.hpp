#pragma once
// The WEnv move executor: a wheel-level controller (sim::Controller) that runs the moves a WEnv
// client sends (protocol.hpp) on the twin's robot. It reads only the robot's sensors (encoders,
// gyro, localisation fix, the sonar) and writes wheel-speed set points and the holding brake: the
// drives' motor model (robot::DriveLaw) turns them into torques. It never moves a body.
//
// moves   : moveForward / moveBackward: the wheels' set point is the cruise speed for T ms (the
//           drives ramp up within their torque envelope, so a loaded robot gets less far), the
//           heading held on the gyro; after T the set point is zero (the drives brake) and the
//           holding brake closes once the wheels have stopped. turnLeft / turnRight: the robot
//           first comes to rest, then turns 90 degrees to the next cardinal heading, closed-loop on
//           the heading from the gyro and the localisation fix, with a yaw-rate profile that takes
//           about T ms when the drives can (omega_max, alpha), longer when they cannot; it ends when
//           the heading has settled. T = -1: until an alarm (a turn ignores it). alarm: the running
//           move ends -interrupted and the robot makes a controlled stop.
// answers : exactly WEnv's strings (protocol.hpp): endmove at T; a collision the environment reports
//           (Environment::new_contact) is announced at once and the move stops pushing, its endmove
//           "-collision" comes when T has elapsed; a WebSocket move during a move is answered
//           "_notallowed (asynch)" and halts the running move (which ends -interrupted); an HTTP
//           one is answered "notallowed" and the running move goes on; bad input gets the JSON
//           error. Statuses go to every WebSocket client; an HTTP move's final answer also to its
//           request. Everything in and out is logged on the bus (events.jsonl) with the sim time.
// sonar   : the twin's sonar reading as {"sonarName":"sonar1","distance":CM,"axis":"y"} at most
//           once every sonar_period_s of simulated time (a silent sonar sends nothing).
// containers: the Environment handles them (hold/auto_handling.hpp); while it takes or sets one
//           down, a new move waits (its time starts when it starts).
#include <deque>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "robot/params.hpp"
#include "sim/controller.hpp"
#include "wenv/link.hpp"
#include "wenv/protocol.hpp"

namespace cargotwin::wenv {

// what the executor learns from the environment (not from the robot's sensors): WEnv reports
// collisions and handles nothing else the robot could sense
class Environment {
 public:
  virtual ~Environment() = default;
  // the WEnv name of what the robot touched since the last call (wallUp, SLOT1, ...), or nullopt
  virtual std::optional<std::string> new_contact() = 0;
  // the environment's own work at a tick (the containers); robot_idle: no move runs or waits
  virtual void step(const sim::SensorView& v, bool robot_idle, sim::Commands& out, sim::Bus& bus) = 0;
  virtual bool busy() const = 0;             // a container is being taken or set down
  virtual nlohmann::json truth() const = 0;  // the robot's physical state, for the state route
};

struct ExecutorConfig {
  robot::RobotParams params;
  double period_s = 0.02;          // from the scenario's controller_hz
  double v_cruise_m_s = 0.5;       // the robot's cruise speed (basicrobot's v_max)
  double omega_max_rad_s = 1.6;    // the turn's limits (basicrobot's, within the drives with a full load)
  double alpha_rad_s2 = 3.0;
  double heading_gain = 4.0;       // 1/s: yaw-rate set point per rad of heading error while driving
  double fix_gain = 0.25;          // share of each localisation fix's heading taken into the estimate
  double stop_wheel_rad_s = 0.3;   // wheels slower than this: stopped, the holding brake closes
  double turn_timeout_s = 8.0;     // a turn that has not settled after T + this ends -interrupted
  double sonar_period_s = 0.8;
  std::string sonar_name = "sonar1";
  std::string sonar_axis = "y";
  std::size_t history = 32;        // moves kept for the state route
};

class Executor final : public sim::Controller {
 public:
  Executor(std::shared_ptr<Link> link, std::unique_ptr<Environment> env, ExecutorConfig cfg = {});
  void configure(const nlohmann::json& config) override;  // controller_hz from the runner's config
  double period_s() const override { return cfg_.period_s; }
  void start(sim::Bus&) override {}
  void step(const sim::SensorView& v, sim::Commands& out, sim::Bus& bus) override;

  bool moving() const { return active_.has_value(); }
  double yaw_estimate() const { return yaw_; }

 private:
  enum class Phase { idle, drive, turn_prestop, turn, stopping };
  struct Active {
    MoveCommand cmd;
    Origin origin = Origin::websocket;
    std::uint64_t client = 0;
    std::shared_ptr<Waiter> waiter;
    double t0 = 0;             // sim time the move started, s
    double turn_t0 = 0;        // the turn proper (after the robot came to rest)
    double yaw_ref = 0;        // drive: the heading held; turn: the target heading
    double omega_lim = 0;      // turn: the profile's peak yaw rate
    bool collided = false;
    int settle = 0;
    std::uint64_t n = 0;       // the move's number, for the log and the history
  };
  struct Done {
    std::uint64_t n;
    std::string move, origin, answer, target;
    long long time_ms;
    double t_start, t_end;
  };
  void handle(Incoming& in, sim::Bus& bus);
  void begin(const MoveCommand& c, Origin o, std::uint64_t client, std::shared_ptr<Waiter> w, sim::Bus& bus);
  void end(const std::string& answer, sim::Bus& bus);
  void answer_error(const Incoming& in, const std::string& why, sim::Bus& bus);
  void log(sim::Bus& bus, const std::string& id, const std::string& what);
  void estimate(const sim::SensorView& v);
  void publish();

  std::shared_ptr<Link> link_;
  std::unique_ptr<Environment> env_;
  ExecutorConfig cfg_;
  double t_ = 0;
  Phase phase_ = Phase::idle;
  std::optional<Active> active_;
  std::optional<Incoming> deferred_;  // a move waiting for the container handling to finish
  std::deque<Done> done_;
  std::uint64_t moves_ = 0;
  std::size_t refused_seen_ = 0;
  // the estimate from the sensors
  bool have_yaw_ = false, have_enc_ = false;
  double yaw_ = 0, enc_l_ = 0, enc_r_ = 0, w_l_ = 0, w_r_ = 0, v_est_ = 0;
  double w_cmd_ = 0;
  int still_ = 0;
  // contacts: the target touched at the previous tick (a move starting against it ignores it)
  std::optional<std::string> touching_, ignore_;
  std::string last_target_;
  double next_sonar_t_ = 0;
};

}  // namespace cargotwin::wenv
