#include "wenv/executor.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace cargotwin::wenv {

namespace {
constexpr double pi = std::numbers::pi;
double wrap(double a) { return std::remainder(a, 2 * pi); }
// the nearest cardinal heading (hold frame: right 0, down pi/2, left pi, up -pi/2)
double snap(double yaw) { return wrap(std::round(yaw / (pi / 2)) * (pi / 2)); }

// a client's text in a log payload: printable ASCII, no quote that would end the atom, bounded
std::string atom(const std::string& s) {
  std::string o = "'";
  for (std::size_t i = 0; i < s.size() && i < 200; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c == '\'' || c == '\\') o += '\\';
    o += (c >= 32 && c < 127) ? static_cast<char>(c) : '?';
  }
  if (s.size() > 200) o += "...";
  return o + "'";
}

double r3(double v) { return std::round(v * 1000) / 1000; }
}  // namespace

Executor::Executor(std::shared_ptr<Link> link, std::unique_ptr<Environment> env, ExecutorConfig cfg)
    : link_(std::move(link)), env_(std::move(env)), cfg_(std::move(cfg)) {}

void Executor::configure(const nlohmann::json& config) {
  if (config.contains("controller_hz")) {
    const auto& hz = config["controller_hz"];
    if (!hz.is_number() || !(hz.get<double>() > 0))
      throw std::invalid_argument("wenv executor: /controller_hz must be a positive number");
    cfg_.period_s = 1.0 / hz.get<double>();
  }
}

void Executor::log(sim::Bus& bus, const std::string& id, const std::string& what) { bus.emit(id, "wenv", id + "(" + what + ")"); }

void Executor::estimate(const sim::SensorView& v) {
  const double dt = cfg_.period_s;
  if (!have_enc_) {
    enc_l_ = v.enc_left_rad;
    enc_r_ = v.enc_right_rad;
    have_enc_ = true;
  }
  w_l_ = (v.enc_left_rad - enc_l_) / dt;
  w_r_ = (v.enc_right_rad - enc_r_) / dt;
  enc_l_ = v.enc_left_rad;
  enc_r_ = v.enc_right_rad;
  v_est_ = 0.5 * (w_l_ + w_r_) * cfg_.params.wheel_radius_m;
  // heading: the gyro integrated, pulled towards each localisation fix (the gyro drifts; the fix is
  // noisy but unbiased); until the first fix the robot does not know where it faces
  if (have_yaw_) yaw_ = wrap(yaw_ + v.gyro_z_rad_s * dt);
  if (v.fix_fresh) {
    if (!have_yaw_) yaw_ = v.fix_yaw_rad;
    else yaw_ = wrap(yaw_ + cfg_.fix_gain * wrap(v.fix_yaw_rad - yaw_));
    have_yaw_ = true;
  }
  const bool wheels_still = std::abs(w_l_) < cfg_.stop_wheel_rad_s && std::abs(w_r_) < cfg_.stop_wheel_rad_s;
  still_ = wheels_still && std::abs(v.gyro_z_rad_s) < 0.05 ? still_ + 1 : 0;
}

void Executor::answer_error(const Incoming& in, const std::string& why, sim::Bus& bus) {
  log(bus, "wenv_error", std::string(to_string(in.origin)) + "," + std::to_string(in.client) + "," + atom(why));
  const std::string a = json_error();
  if (in.origin == Origin::http) {
    if (in.waiter) in.waiter->answer(a);
  } else {
    // to the one that sent it: another client's mistake is not every client's status
    link_->send_to(in.client, a);
  }
  log(bus, "wenv_status", atom(a));
}

void Executor::begin(const MoveCommand& c, Origin o, std::uint64_t client, std::shared_ptr<Waiter> w, sim::Bus& bus) {
  Active a;
  a.cmd = c;
  a.origin = o;
  a.client = client;
  a.waiter = std::move(w);
  a.t0 = t_;
  a.n = ++moves_;
  const bool turn = c.kind == MoveKind::turnLeft || c.kind == MoveKind::turnRight;
  // a straight move holds the heading it starts with, on the grid's axis when it is close to one
  // (the hold is a grid; a few degrees off at the start would otherwise stay for good)
  a.yaw_ref = std::abs(wrap(yaw_ - snap(yaw_))) < 15 * pi / 180 ? snap(yaw_) : yaw_;
  ignore_ = touching_;  // a move that starts against something is not a new collision with it
  active_ = a;
  phase_ = turn ? Phase::turn_prestop : Phase::drive;
  log(bus, "wenv_move", std::to_string(a.n) + "," + to_string(c.kind) + "," + std::to_string(c.time_ms) + "," + to_string(o));
  if (c.time_ms == 0) end(endmove_done(c.kind), bus);
}

void Executor::end(const std::string& answer, sim::Bus& bus) {
  if (!active_) return;
  Active a = std::move(*active_);
  active_.reset();
  link_->broadcast(answer);
  if (a.waiter) a.waiter->answer(answer);
  log(bus, "wenv_status", atom(answer));
  log(bus, "wenv_end", std::to_string(a.n) + "," + std::to_string(r3(t_ - a.t0)));
  done_.push_back({a.n, to_string(a.cmd.kind), to_string(a.origin), answer, a.collided ? last_target_ : "", a.cmd.time_ms, a.t0, t_});
  while (done_.size() > cfg_.history) done_.pop_front();
  phase_ = Phase::stopping;
  w_cmd_ = 0;
}

void Executor::handle(Incoming& in, sim::Bus& bus) {
  if (in.kind == Incoming::disconnect) {
    log(bus, "wenv_client", "gone," + std::to_string(in.client));
    // nobody is left to send the alarm that ends this move: the environment stops the robot
    if (active_ && active_->origin == Origin::websocket && active_->client == in.client) {
      log(bus, "wenv_error", "websocket," + std::to_string(in.client) + ",'the client that started the move disconnected: the move is halted'");
      end(endmove_interrupted(active_->cmd.kind), bus);
    }
    if (deferred_ && deferred_->origin == Origin::websocket && deferred_->client == in.client) deferred_.reset();
    return;
  }
  if (in.kind == Incoming::binary) {
    answer_error(in, "a binary frame of " + std::to_string(in.body.size()) + " bytes; allowed: text frames with a JSON command", bus);
    return;
  }
  log(bus, "wenv_command", std::string(to_string(in.origin)) + "," + std::to_string(in.client) + "," + atom(in.body));
  const Parsed p = parse_command(in.body);
  if (!p.cmd) {
    answer_error(in, p.error, bus);
    return;
  }
  const MoveCommand c = *p.cmd;
  if (c.kind == MoveKind::alarm) {
    const bool ran = active_.has_value() || deferred_.has_value();
    if (active_) end(endmove_interrupted(active_->cmd.kind), bus);
    if (deferred_) {
      if (const auto d = parse_command(deferred_->body); d.cmd) {
        const std::string a = endmove_interrupted(d.cmd->kind);
        link_->broadcast(a);
        if (deferred_->waiter) deferred_->waiter->answer(a);
        log(bus, "wenv_status", atom(a));
      }
      deferred_.reset();
    }
    // over the WebSocket an alarm has no answer of its own
    if (in.origin == Origin::http && in.waiter) {
      in.waiter->answer(halt_answer(ran));
      log(bus, "wenv_status", atom(halt_answer(ran)));
    }
    return;
  }
  if (active_ || deferred_) {
    if (in.origin == Origin::http) {
      // HTTP is synchronous: the running move goes on, this one is refused
      in.waiter->answer(notallowed_http(c.kind));
      log(bus, "wenv_status", atom(notallowed_http(c.kind)));
      return;
    }
    const std::string a = notallowed_async(c.kind);
    link_->broadcast(a);
    log(bus, "wenv_status", atom(a));
    if (active_) end(endmove_interrupted(active_->cmd.kind), bus);
    if (deferred_) {
      if (const auto d = parse_command(deferred_->body); d.cmd) {
        const std::string ai = endmove_interrupted(d.cmd->kind);
        link_->broadcast(ai);
        if (deferred_->waiter) deferred_->waiter->answer(ai);
        log(bus, "wenv_status", atom(ai));
      }
      deferred_.reset();
    }
    return;
  }
  if (env_ && env_->busy()) {
    deferred_ = std::move(in);
    log(bus, "wenv_wait", "'a container is being handled: the move starts when it is done'");
    return;
  }
  begin(c, in.origin, in.client, in.waiter, bus);
}

void Executor::step(const sim::SensorView& v, sim::Commands& out, sim::Bus& bus) {
  t_ = v.t;
  estimate(v);
  for (auto& in : link_->take()) handle(in, bus);
  if (const std::size_t r = link_->refused(); r > refused_seen_) {
    log(bus, "wenv_error", "any,0,'" + std::to_string(r - refused_seen_) + " commands refused: more than " +
                               std::to_string(Link::max_inbox) + " waiting at once (answered with the JSON error)'");
    refused_seen_ = r;
  }
  if (deferred_ && !active_ && !(env_ && env_->busy())) {
    Incoming in = std::move(*deferred_);
    deferred_.reset();
    begin(*parse_command(in.body).cmd, in.origin, in.client, in.waiter, bus);
  }

  // collisions, as the environment sees them
  const auto contact = env_ ? env_->new_contact() : std::nullopt;
  if (!contact) ignore_.reset();
  touching_ = contact;
  if (active_ && contact && !active_->collided && contact != ignore_) {
    active_->collided = true;
    last_target_ = *contact;
    const std::string a = collision(active_->cmd.kind, *contact);
    link_->broadcast(a);
    log(bus, "wenv_status", atom(a));
  }

  const auto& p = cfg_.params;
  const double b = p.wheel_half_track_m, r = p.wheel_radius_m, dt = cfg_.period_s;
  double v_sp = 0, w_sp = 0;
  bool brake = false;
  if (!have_yaw_) {
    brake = true;  // no heading yet (before the first fix): hold still
  } else if (active_ && phase_ == Phase::drive) {
    Active& a = *active_;
    const double sign = a.cmd.kind == MoveKind::moveBackward ? -1.0 : 1.0;
    // after a collision the move stops pushing; its end still comes when T has elapsed
    v_sp = a.collided ? 0.0 : sign * cfg_.v_cruise_m_s;
    w_sp = a.collided ? 0.0 : std::clamp(cfg_.heading_gain * wrap(a.yaw_ref - yaw_), -1.0, 1.0);
    if (a.cmd.time_ms >= 0 && t_ - a.t0 >= a.cmd.time_ms / 1000.0 - 1e-9)
      end(a.collided ? endmove_collision(a.cmd.kind) : endmove_done(a.cmd.kind), bus);
  } else if (active_ && phase_ == Phase::turn_prestop) {
    Active& a = *active_;
    // a turn in place starts from rest: a robot still rolling would sweep sideways while turning
    if (still_ >= 2) {
      const double dir = a.cmd.kind == MoveKind::turnLeft ? -1.0 : 1.0;  // hold frame: left lowers the yaw
      a.yaw_ref = wrap(snap(yaw_) + dir * pi / 2);
      a.turn_t0 = t_;
      // the peak yaw rate of a trapezoid (accelerating at alpha) that covers the angle in the time
      // left of T; the drives' limit when that is too short
      const double theta = std::abs(wrap(a.yaw_ref - yaw_));
      const double D = std::max(0.0, a.cmd.time_ms / 1000.0 - (t_ - a.t0));
      const double disc = D * D - 4.0 * theta / cfg_.alpha_rad_s2;
      a.omega_lim = disc > 0 ? std::min(cfg_.omega_max_rad_s, 0.5 * cfg_.alpha_rad_s2 * (D - std::sqrt(disc))) : cfg_.omega_max_rad_s;
      a.omega_lim = std::max(a.omega_lim, 0.2);
      phase_ = Phase::turn;
    }
  }
  if (active_ && phase_ == Phase::turn) {
    Active& a = *active_;
    const double e = wrap(a.yaw_ref - yaw_);
    const double mag = std::min(a.omega_lim, std::sqrt(2.0 * cfg_.alpha_rad_s2 * std::abs(e)));
    const double w_des = std::abs(e) < 0.05 ? 3.0 * e : std::copysign(mag, e);
    w_cmd_ += std::clamp(w_des - w_cmd_, -cfg_.alpha_rad_s2 * dt, cfg_.alpha_rad_s2 * dt);
    w_sp = a.collided ? 0.0 : w_cmd_;
    a.settle = std::abs(e) < 0.4 * pi / 180 && std::abs(v.gyro_z_rad_s) < 0.03 ? a.settle + 1 : 0;
    if (a.settle >= 3) {
      end(a.collided ? endmove_collision(a.cmd.kind) : endmove_done(a.cmd.kind), bus);
    } else if (t_ - a.t0 > std::max(0.0, a.cmd.time_ms / 1000.0) + cfg_.turn_timeout_s) {
      log(bus, "wenv_error", "any,0,'the turn did not settle within " + std::to_string(cfg_.turn_timeout_s) + " s after T'");
      end(a.collided ? endmove_collision(a.cmd.kind) : endmove_interrupted(a.cmd.kind), bus);
    }
  }
  if (!active_ && phase_ == Phase::stopping) {
    // set point zero: the drives brake; the holding brake once the wheels have stopped
    if (still_ >= 2) phase_ = Phase::idle;
  }
  if (!active_ && phase_ == Phase::idle) brake = true;
  if (!active_) {
    // the move ended at this tick (or none runs): no set point beyond its end
    v_sp = w_sp = 0;
    w_cmd_ = 0;
  }
  out.wheel_left_rad_s = brake ? 0.0 : (v_sp + w_sp * b) / r;
  out.wheel_right_rad_s = brake ? 0.0 : (v_sp - w_sp * b) / r;
  out.brake = brake;
  out.gripper = sim::GripperCommand::none;

  if (env_) env_->step(v, !active_ && !deferred_ && phase_ == Phase::idle, out, bus);

  if (v.sonar_fresh && v.sonar_valid && t_ + 1e-9 >= next_sonar_t_) {
    next_sonar_t_ = t_ + cfg_.sonar_period_s;
    link_->broadcast(sonar_message(cfg_.sonar_name, std::llround(v.sonar_cm), cfg_.sonar_axis));
  }
  publish();
}

void Executor::publish() {
  nlohmann::json j;
  j["t"] = r3(t_);
  const char* ph = "idle";
  switch (phase_) {
    case Phase::idle: ph = "idle"; break;
    case Phase::drive: ph = "drive"; break;
    case Phase::turn_prestop:
    case Phase::turn: ph = "turn"; break;
    case Phase::stopping: ph = "stopping"; break;
  }
  j["phase"] = ph;
  j["move"] = active_ ? nlohmann::json(to_string(active_->cmd.kind)) : nlohmann::json(nullptr);
  j["robot"] = env_ ? env_->truth() : nlohmann::json::object();
  j["moves"] = nlohmann::json::array();
  for (const auto& d : done_)
    j["moves"].push_back({{"n", d.n}, {"move", d.move}, {"time", d.time_ms}, {"origin", d.origin}, {"t_start", r3(d.t_start)},
                          {"t_end", r3(d.t_end)}, {"answer", d.answer}, {"target", d.target}});
  link_->publish(j.dump());
}

}  // namespace cargotwin::wenv
