#include "robot/basicrobot.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "sim/term.hpp"

namespace cargotwin::robot {

namespace {
constexpr double pi = std::numbers::pi;
double wrap(double a) {
  while (a > pi) a -= 2 * pi;
  while (a < -pi) a += 2 * pi;
  return a;
}
std::string or_n(const std::string& s) { return s.empty() ? "n" : s; }
// the nearest cardinal heading to a yaw
Dir nearest_dir(double yaw) {
  const int k = static_cast<int>(std::lround(wrap(yaw) / (pi / 2)));  // -2..2
  switch ((k + 4) % 4) {
    case 0: return Dir::right;
    case 1: return Dir::down;
    case 2: return Dir::left;
    default: return Dir::up;
  }
}
}  // namespace

BasicRobot::BasicRobot(BasicRobotConfig cfg)
    : cfg_(std::move(cfg)),
      x_(cfg_.map.cx(cfg_.start.x)),
      y_(cfg_.map.cy(cfg_.start.y)),
      yaw_(dir_yaw(cfg_.start_dir)) {}

GridCell BasicRobot::cell() const {
  return {static_cast<int>(std::floor(x_ / cfg_.map.cell_m)), static_cast<int>(std::floor(y_ / cfg_.map.cell_m))};
}
Dir BasicRobot::dir() const { return nearest_dir(yaw_); }

std::string BasicRobot::task() const {
  if (halted_) return "halted (alarm)";
  switch (mode_) {
    case Mode::moverobot: return "moverobot to (" + std::to_string(target_.x) + "," + std::to_string(target_.y) + ")";
    case Mode::step: return "step";
    case Mode::cmd: return "cmd";
    case Mode::setdirection: return "setdirection";
    case Mode::idle: break;
  }
  return "idle";
}

std::string BasicRobot::map_text() const {
  std::string s;
  const GridCell me = cell();
  for (int y = 0; y < cfg_.map.rows; ++y) {
    if (y) s += '/';
    for (int x = 0; x < cfg_.map.cols; ++x) s += (GridCell{x, y} == me) ? 'r' : cfg_.map.is_free({x, y}) ? '1' : 'X';
  }
  return s;
}

void BasicRobot::begin_prim() {
  prim_t0_ = t_;
  prim_x0_ = x_;
  prim_y0_ = y_;
}

void BasicRobot::halt() {
  prims_.clear();
  v_cmd_ = w_cmd_ = 0;
  brake_ = true;
}

void BasicRobot::finish(bool ok, const std::string& cause, sim::Bus& bus) {
  const Mode m = mode_;
  const std::string to = requester_;
  mode_ = Mode::idle;
  prims_.clear();
  blocked_since_ = -1;
  v_cmd_ = w_cmd_ = 0;
  brake_ = true;  // hold still between commands
  if (to.empty()) return;
  switch (m) {
    case Mode::moverobot: {
      if (ok) {
        bus.reply("moverobotdone", name_, to, "moverobotdone(ok)");
      } else {
        const std::string todo = plan_.size() >= done_.size() ? plan_.substr(done_.size()) : "";
        bus.reply("moverobotfailed", name_, to, sim::make_term("moverobotfailed", {or_n(done_), or_n(todo)}));
      }
      break;
    }
    case Mode::step: {
      const long ms = std::lround((t_ - step_t0_) * 1000.0);
      if (ok)
        bus.reply("stepdone", name_, to, "stepdone(ok)");
      else
        bus.reply("stepfailed", name_, to, sim::make_term("stepfailed", {std::to_string(ms), cause}));
      break;
    }
    case Mode::setdirection:
      bus.reply(ok ? "setdirectiondone" : "setdirectionfailed", name_, to, sim::make_term("dir", {to_string(dir())}));
      break;
    case Mode::cmd:
    case Mode::idle: break;
  }
  requester_.clear();
}

void BasicRobot::start_moverobot(GridCell target, const std::string& requester, sim::Bus& bus) {
  mode_ = Mode::moverobot;
  requester_ = requester;
  target_ = target;
  done_.clear();
  prims_.clear();
  halted_ = false;
  brake_ = false;
  // re-centre first: drive to the centre of the cell the robot is in, on the nearest cardinal
  // heading, so the plan starts from where the robot really is
  const GridCell c = cell();
  const Dir d = dir();
  const double cx = cfg_.map.cx(c.x), cy = cfg_.map.cy(c.y);
  if (std::abs(wrap(yaw_ - dir_yaw(d))) > 2.0 * pi / 180) prims_.push_back({Prim::turn, 0, 0, dir_yaw(d), 0, 0, 0});
  if (std::hypot(x_ - cx, y_ - cy) > 0.015) prims_.push_back({Prim::straight, cx, cy, dir_yaw(d), 0, 0, 0});
  auto p = plan(cfg_.map, c, d, target);
  if (!p) {
    plan_.clear();
    bus.reply("moverobotfailed", name_, requester, sim::make_term("moverobotfailed", {"n", "n"}));
    mode_ = Mode::idle;
    requester_.clear();
    prims_.clear();
    return;
  }
  plan_ = *p;
  // compile the plan: runs of w become one straight (the robot does not stop in between cells)
  GridCell at = c;
  Dir h = d;
  for (std::size_t i = 0; i < plan_.size();) {
    if (plan_[i] == 'w') {
      int n = 0;
      while (i < plan_.size() && plan_[i] == 'w') {
        ++n;
        ++i;
      }
      at.x += dx(h) * n;
      at.y += dy(h) * n;
      prims_.push_back({Prim::straight, cfg_.map.cx(at.x), cfg_.map.cy(at.y), dir_yaw(h), n, 0, 0});
    } else {
      h = plan_[i] == 'l' ? turn_left(h) : turn_right(h);
      prims_.push_back({Prim::turn, 0, 0, dir_yaw(h), -(plan_[i] == 'l' ? 1 : 2), 0, 0});
      ++i;
    }
  }
  begin_prim();
  cells_counted_ = 0;
  settle_ = 0;
  if (prims_.empty()) finish(true, "", bus);
}

void BasicRobot::on_message(const sim::Message& m, sim::Bus& bus) {
  if (m.type == sim::MsgType::event) {
    if (m.id == "alarm") {
      halted_ = true;
      // the running command ends at once; a controlled stop: the drives ramp the speed down within
      // their means, and the holding brake closes once the ramp is down. (Slamming the holding
      // brake at full speed locked the wheels and the chassis sprang back.)
      const double v = v_cmd_, w = w_cmd_;
      const bool running = mode_ != Mode::idle;
      if (running) finish(false, "alarm", bus);
      halt();
      v_cmd_ = v;
      w_cmd_ = w;
      stopping_ = running || std::abs(v) > 1e-6 || std::abs(w) > 1e-6;  // a parked robot stays braked
    }
    return;
  }
  if (m.to != name_) return;
  const auto term = sim::parse_term(m.payload);
  auto arg = [&](std::size_t i) -> std::string { return term && i < term->args.size() ? term->args[i] : ""; };
  auto busy_refuse = [&]() {
    // a new motion command replaces the running one: the old one ends failed
    if (mode_ != Mode::idle) finish(false, "interrupted", bus);
  };
  if (m.id == "moverobot") {
    busy_refuse();
    try {
      start_moverobot({std::stoi(arg(0)), std::stoi(arg(1))}, m.from, bus);
    } catch (const std::exception&) {
      bus.reply("moverobotfailed", name_, m.from, "moverobotfailed(n,bad_target)");
    }
  } else if (m.id == "step") {
    busy_refuse();
    double ms = 0;
    try {
      ms = std::stod(arg(0));
    } catch (const std::exception&) {
      ms = -1;
    }
    mode_ = Mode::step;
    requester_ = m.from;
    step_t0_ = t_;
    halted_ = false;
    brake_ = false;
    if (ms <= 0) {
      finish(false, "bad_time", bus);
      return;
    }
    prims_ = {{Prim::drive, 0, 0, 0, 0, ms / 1000.0, cfg_.v_max_m_s}};
    begin_prim();
  } else if (m.id == "cmd") {
    const std::string mv = arg(0);
    if (mode_ != Mode::idle && mode_ != Mode::cmd) finish(false, "interrupted", bus);
    mode_ = Mode::cmd;
    requester_.clear();
    halted_ = false;
    brake_ = false;
    prims_.clear();
    begin_prim();
    settle_ = 0;
    const Dir d = dir();
    if (mv == "w") prims_ = {{Prim::drive, 0, 0, 0, 0, 1e9, cfg_.v_max_m_s}};
    else if (mv == "s") prims_ = {{Prim::drive, 0, 0, 0, 0, 1e9, -cfg_.v_max_m_s}};
    else if (mv == "a" || mv == "l") prims_ = {{Prim::turn, 0, 0, dir_yaw(turn_left(d)), 0, 0, 0}};
    else if (mv == "d" || mv == "r") prims_ = {{Prim::turn, 0, 0, dir_yaw(turn_right(d)), 0, 0, 0}};
    else finish(true, "", bus);  // h (and anything else): halt
  } else if (m.id == "setdirection") {
    const auto d = dir_from_string(arg(0));
    if (mode_ != Mode::idle) finish(false, "interrupted", bus);
    mode_ = Mode::setdirection;
    requester_ = m.type == sim::MsgType::request ? m.from : "";
    halted_ = false;
    brake_ = false;
    if (!d) {
      finish(false, "bad_direction", bus);
      return;
    }
    prims_ = {{Prim::turn, 0, 0, dir_yaw(*d), 0, 0, 0}};
    begin_prim();
    settle_ = 0;
  } else if (m.id == "getrobotstate") {
    const GridCell c = cell();
    bus.reply("robotstate", name_, m.from,
              "robotstate(pos(" + std::to_string(c.x) + "," + std::to_string(c.y) + ")," + to_string(dir()) + ")");
  } else if (m.id == "getenvmap") {
    bus.reply("envmap", name_, m.from, "envmap(" + map_text() + ")");
  } else if (m.id == "engage") {
    const std::string owner = arg(0).empty() ? m.from : arg(0);
    if (engaged_by_.empty() || engaged_by_ == owner) {
      engaged_by_ = owner;
      bus.reply("engagedone", name_, m.from, "engagedone(" + owner + ")");
    } else {
      bus.reply("engagerefused", name_, m.from, "engagerefused(" + owner + ")");
    }
  } else if (m.id == "disengage") {
    engaged_by_.clear();
  }
}

void BasicRobot::estimate(const sim::SensorView& v, double dt) {
  if (!have_enc_) {
    enc_l_ = v.enc_left_rad;
    enc_r_ = v.enc_right_rad;
    have_enc_ = true;
  }
  const double dl = v.enc_left_rad - enc_l_, dr = v.enc_right_rad - enc_r_;
  enc_l_ = v.enc_left_rad;
  enc_r_ = v.enc_right_rad;
  w_l_ = dl / dt;
  w_r_ = dr / dt;
  const double ds = 0.5 * (dl + dr) * cfg_.params.wheel_radius_m;
  const double dyaw = v.gyro_z_rad_s * dt;
  const double mid = yaw_ + 0.5 * dyaw;
  x_ += ds * std::cos(mid);
  y_ += ds * std::sin(mid);
  yaw_ = wrap(yaw_ + dyaw);
  // encoder speed, lightly filtered (the encoders are quantised)
  v_est_ += 0.5 * (ds / dt - v_est_);
  w_est_ = v.gyro_z_rad_s;
  enc_s_ += ds;
  if (v.fix_fresh) {
    // slip: compare the distance the encoders report with the distance the fixes show
    fixes_.push_back({v.t, v.fix_x_m, v.fix_y_m, enc_s_});
    while (fixes_.size() > 2 && v.t - fixes_[1].t >= cfg_.slip_window_s) fixes_.erase(fixes_.begin());
    const auto& a = fixes_.front();
    if (v.t - a.t >= cfg_.slip_window_s - 1e-9) {
      const double d_fix = std::hypot(v.fix_x_m - a.x, v.fix_y_m - a.y);
      const double d_enc = std::abs(enc_s_ - a.enc_s);
      if (std::abs(d_enc - d_fix) > cfg_.slip_abs_m + cfg_.slip_rel * d_fix) slip_until_ = v.t + cfg_.slip_hold_s;
    }
    x_ += cfg_.fix_gain * (v.fix_x_m - x_);
    y_ += cfg_.fix_gain * (v.fix_y_m - y_);
    yaw_ = wrap(yaw_ + cfg_.fix_gain * wrap(v.fix_yaw_rad - yaw_));
  }
}

void BasicRobot::drive_fault(sim::Bus& bus, sim::Commands& out) {
  ++drive_faults_;
  finish(false, "drive_fault", bus);
  halt();
  sp_l_ = sp_r_ = 0;
  out.wheel_left_rad_s = out.wheel_right_rad_s = 0;
  out.brake = true;
}

void BasicRobot::tick(const sim::SensorView& v, double dt, sim::Commands& out, sim::Bus& bus) {
  t_ = v.t;
  estimate(v, dt);
  const auto& p = cfg_.params;
  const double cell = cfg_.map.cell_m;
  double v_des = 0, w_des = 0;
  bool primitive_done = false;

  // a drive that does not follow its set point: brake now and end the command failed
  auto lagging = [&](double sp, double w) {
    return std::abs(sp) > cfg_.drive_min_rad_s && std::copysign(1.0, sp) * w < cfg_.drive_follow * std::abs(sp);
  };
  if (!prims_.empty() && (lagging(sp_l_, w_l_) || lagging(sp_r_, w_r_))) {
    if (lag_since_ < 0) lag_since_ = t_;
  } else {
    lag_since_ = -1;
  }
  if (lag_since_ >= 0 && t_ - lag_since_ >= cfg_.drive_fault_s - 1e-9) {
    lag_since_ = -1;
    drive_fault(bus, out);
    return;
  }

  if (!prims_.empty()) {
    Prim& pr = prims_.front();
    const double elapsed = t_ - prim_t0_;
    if (pr.kind == Prim::straight) {
      const double dxl = std::cos(pr.dir_yaw), dyl = std::sin(pr.dir_yaw);
      const double s_rem = (pr.tx - x_) * dxl + (pr.ty - y_) * dyl;  // signed distance left
      const double e_right = (x_ - pr.tx) * (-dyl) + (y_ - pr.ty) * dxl;  // cross-track, + = right of the line
      // cells entered so far count as done (a cell is entered when the centre crosses its edge)
      if (pr.cells > 0) {
        const int entered = std::clamp(static_cast<int>(std::floor(pr.cells - s_rem / cell + 0.5)), 0, pr.cells - 1);
        while (cells_counted_ < entered) {
          done_ += 'w';
          ++cells_counted_;
        }
      }
      // obstacle in the next cell ahead (only when moving forward)
      const double look = std::min(std::max(s_rem, 0.0), cell) + p.chassis_radius_m + 0.03;
      const bool blocked = s_rem > 0.03 && v.front_range_m < look;
      if (blocked) {
        if (blocked_since_ < 0) blocked_since_ = t_;
        v_des = 0;
        if (t_ - blocked_since_ > cfg_.obstacle_wait_s) {
          finish(false, "obstacle", bus);
          out.brake = true;
          out.wheel_left_rad_s = out.wheel_right_rad_s = 0;
          v_cmd_ = 0;
          return;
        }
      } else {
        blocked_since_ = -1;
        const double vmax = slipping() ? cfg_.slip_v_max_m_s : cfg_.v_max_m_s;
        const double adec = slipping() ? cfg_.slip_a_dec_m_s2 : cfg_.a_dec_m_s2;
        const double mag = std::min(vmax, std::sqrt(2.0 * adec * std::abs(s_rem)));
        v_des = std::abs(s_rem) < 0.03 ? 2.0 * s_rem : std::copysign(mag, s_rem);
      }
      // never into something: whatever the plan says, stop short of an obstacle right ahead
      if (v_des > 0 && v.front_range_m < p.chassis_radius_m + cfg_.stop_margin_m) v_des = 0;
      // heading towards the line (pure-pursuit-like), reversed when backing up
      const double back = s_rem < 0 ? -1.0 : 1.0;
      const double yaw_ref = pr.dir_yaw - back * std::atan(4.0 * e_right) * (std::abs(s_rem) > 0.03 ? 1.0 : 0.0);
      w_des = std::clamp(4.0 * wrap(yaw_ref - yaw_), -1.0, 1.0);
      if (std::abs(s_rem) < 0.004 && std::abs(v_est_) < 0.01) {
        if (++settle_ >= 3) primitive_done = true;
      } else {
        settle_ = 0;
      }
      // a straight that makes no progress for long is stuck (a stalled motor, a wheel spinning)
      const double expected = std::abs(s_rem) / std::max(cfg_.v_max_m_s, 0.05) + 4.0;
      if (elapsed > 60.0 || (blocked_since_ < 0 && elapsed > expected + std::abs((pr.cells + 1) * cell) / 0.05)) {
        finish(false, "stalled", bus);
        out.brake = true;
        return;
      }
    } else if (pr.kind == Prim::turn) {
      // a turn in place that moves the chassis: one wheel is not driving (the other one drags the
      // robot along): brake before it sweeps into something
      if (std::hypot(x_ - prim_x0_, y_ - prim_y0_) > cfg_.turn_drift_m) {
        drive_fault(bus, out);
        return;
      }
      const double e = wrap(pr.dir_yaw - yaw_);
      const double mag = std::min(cfg_.omega_max_rad_s, std::sqrt(2.0 * cfg_.alpha_rad_s2 * std::abs(e)));
      w_des = std::abs(e) < 0.05 ? 3.0 * e : std::copysign(mag, e);
      if (std::abs(e) < 0.4 * pi / 180 && std::abs(w_est_) < 0.03) {
        if (++settle_ >= 3) primitive_done = true;
      } else {
        settle_ = 0;
      }
      if (elapsed > 30.0) {
        finish(false, "stalled", bus);
        out.brake = true;
        return;
      }
    } else if (pr.kind == Prim::drive) {
      const double look = cell * 0.5 + p.chassis_radius_m;
      if (pr.speed > 0 && v.front_range_m < look) {
        finish(false, "obstacle", bus);
        out.brake = true;
        return;
      }
      v_des = pr.speed;
      if (elapsed >= pr.duration) primitive_done = true;
    }
  }

  if (primitive_done) {
    const Prim pr = prims_.front();
    prims_.erase(prims_.begin());
    if (mode_ == Mode::moverobot && pr.kind == Prim::straight && pr.cells > 0) {
      while (cells_counted_ < pr.cells) {
        done_ += 'w';
        ++cells_counted_;
      }
    }
    if (mode_ == Mode::moverobot && pr.kind == Prim::turn && pr.cells < 0) done_ += (pr.cells == -1 ? 'l' : 'r');
    cells_counted_ = 0;
    settle_ = 0;
    begin_prim();
    if (prims_.empty()) finish(true, "", bus);
  }

  // rate limits on the commanded motion
  const double dv = std::clamp(v_des - v_cmd_, -cfg_.a_dec_m_s2 * 1.5 * dt, cfg_.a_acc_m_s2 * dt);
  v_cmd_ = std::abs(v_des) < std::abs(v_cmd_) ? v_cmd_ + std::clamp(v_des - v_cmd_, -cfg_.a_dec_m_s2 * 1.5 * dt, cfg_.a_dec_m_s2 * 1.5 * dt)
                                               : v_cmd_ + dv;
  w_cmd_ += std::clamp(w_des - w_cmd_, -cfg_.alpha_rad_s2 * dt, cfg_.alpha_rad_s2 * dt);
  if (!prims_.empty()) stopping_ = false;
  // the ramp is down: the holding brake closes
  if (stopping_ && std::abs(v_cmd_) < 1e-3 && std::abs(w_cmd_) < 1e-3) stopping_ = false;
  if (prims_.empty() && !stopping_) {
    v_cmd_ = 0;
    w_cmd_ = 0;
  } else {
    brake_ = false;
  }
  // differential drive: a positive (hold-frame) yaw rate turns right, so the left wheel is faster
  const double b = p.wheel_half_track_m, r = p.wheel_radius_m;
  out.wheel_left_rad_s = (v_cmd_ + w_cmd_ * b) / r;
  out.wheel_right_rad_s = (v_cmd_ - w_cmd_ * b) / r;
  out.brake = brake_ && prims_.empty() && !stopping_;
  if (stopping_) brake_ = true;  // closes once the ramp is down
  sp_l_ = out.wheel_left_rad_s;
  sp_r_ = out.wheel_right_rad_s;
}

}  // namespace cargotwin::robot
