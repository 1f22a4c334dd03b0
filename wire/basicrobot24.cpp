#include "wire/basicrobot24.hpp"

namespace cargotwin::wire {

std::string_view robotstate_word(Dir d) {
  switch (d) {
    case Dir::up: return "UP";
    case Dir::down: return "DOWN";
    case Dir::left: return "LEFT";
    case Dir::right: return "RIGHT";
  }
  return "DOWN";
}

std::string_view to_string(NoteKind k) {
  switch (k) {
    case NoteKind::bad_payload: return "bad_payload";
    case NoteKind::unhandled: return "unhandled";
    case NoteKind::wrong_type: return "wrong_type";
    case NoteKind::not_owner: return "not_owner";
    case NoteKind::queue_full: return "queue_full";
  }
  return "unhandled";
}

namespace {

// the answering actors of the running basicrobot24 (its replies come from delegates)
const char* const k_engager = "engager";
const char* const k_robotpos = "robotpos";
const char* const k_planexec = "planexec";

Term a(std::string s) { return Term::atom(std::move(s)); }
Term n(std::int64_t v) { return Term::number(v); }
Term c(std::string f, std::vector<Term> args) { return Term::compound(std::move(f), std::move(args)); }
std::string or_n(const std::string& s) { return s.empty() ? "n" : s; }

// a plan as doplan writes it: an atom `wwl`, a list `[w,w,l]` (atoms, joined) or a quoted atom;
// blanks, brackets and commas are dropped as the running planexec does. nullopt: not a plan.
std::optional<std::string> plan_moves(const Term& t) {
  std::string s;
  if (t.kind == Term::Kind::atom || t.kind == Term::Kind::quoted) {
    for (const char ch : t.text)
      if (ch != ' ' && ch != '[' && ch != ']' && ch != ',') s += ch;
  } else if (t.kind == Term::Kind::list) {
    for (const auto& e : t.args) {
      if (e.kind != Term::Kind::atom) return std::nullopt;
      s += e.text;
    }
  } else {
    return std::nullopt;
  }
  for (const char ch : s)
    if (ch != 'w' && ch != 's' && ch != 'l' && ch != 'r') return std::nullopt;
  return s;
}

std::optional<int> int_arg(const Term& t, std::size_t i) {
  if (t.kind != Term::Kind::compound || i >= t.args.size() || !t.args[i].is_int()) return std::nullopt;
  const auto v = t.args[i].integer;
  if (v < -1000000000 || v > 1000000000) return std::nullopt;
  return static_cast<int>(v);
}

std::string arg_name(const Term& t, std::size_t i) {
  if (t.kind != Term::Kind::compound || i >= t.args.size()) return "";
  return t.args[i].name_text();
}

}  // namespace

BasicRobot24::BasicRobot24(Motion& motion, BasicRobot24Config cfg)
    : motion_(motion), cfg_(std::move(cfg)), step_ms_(cfg_.default_step_ms) {}

void BasicRobot24::reply(Output& out, std::uint64_t conn, std::string answerer, const std::string& to, const std::string& id,
                         Term payload) {
  QakMsg m;
  m.id = id;
  m.type = MsgType::reply;
  m.sender = std::move(answerer);
  m.receiver = to;
  m.content = std::move(payload);
  m.seq = ++seq_;
  out.replies.push_back({conn, std::move(m)});
}

void BasicRobot24::note(Output& out, std::uint64_t conn, NoteKind k, std::string text) {
  out.notes.push_back({conn, k, cfg_.actor + ": " + std::move(text)});
}

void BasicRobot24::robotstate(Output& out, std::uint64_t conn, const std::string& to) {
  const RobotPose p = motion_.pose();
  reply(out, conn, k_robotpos, to, "robotstate",
        c("robotstate", {c("pos", {n(p.cell.x), n(p.cell.y)}), Term::variable(std::string(robotstate_word(p.dir)))}));
}

void BasicRobot24::handle(const QakMsg& m, std::uint64_t conn, Output& out) {
  if (m.type == MsgType::event) {
    if (m.id == "alarm") {
      // the running plan stops after its current move; with nothing running the alarm changes nothing
      if (running_ == Running::moverobot || running_ == Running::doplan) motion_.alarm();
    }
    return;  // other events do not concern basicrobot24
  }
  if (m.receiver != cfg_.actor) {
    note(out, conn, NoteKind::unhandled, "a message to " + m.receiver + " reached the basicrobot context's logic; only " + cfg_.actor + " is here");
    return;
  }
  if (running_ != Running::none || !waiting_.empty()) {
    // engage/disengage are the engager's, never delayed; queries wait only while robotpos is busy
    const bool robotpos_busy = running_ == Running::moverobot || running_ == Running::turn;
    const bool now = m.id == "engage" || m.id == "disengage" ||
                     ((m.id == "getrobotstate" || m.id == "getenvmap") && !robotpos_busy && waiting_.empty());
    if (!now) {
      if (waiting_.size() >= cfg_.max_waiting) {
        note(out, conn, NoteKind::queue_full, m.id + " from " + m.sender + " dropped: " + std::to_string(cfg_.max_waiting) +
                                                  " messages already wait for the running motion to end");
        return;
      }
      waiting_.push_back({m, conn});
      return;
    }
  }
  dispatch_now(m, conn, out);
}

bool BasicRobot24::dispatch_now(const QakMsg& m, std::uint64_t conn, Output& out) {
  const Term& p = m.content;
  const std::string& from = m.sender;
  auto want = [&](MsgType t) {
    if (m.type == t) return true;
    note(out, conn, NoteKind::wrong_type, m.id + " came as a " + std::string(type_name(m.type)) + "; basicrobot24 takes it as a " +
                                              std::string(type_name(t)) + " (dropped)");
    return false;
  };

  if (m.id == "engage") {
    if (!want(MsgType::request)) return true;
    if (!p.is("engage")) note(out, conn, NoteKind::bad_payload, "engage's payload is " + print(p) + "; expected engage(OWNER,STEPTIME)");
    if (!owner_.empty() && from != owner_ && from != cfg_.console) {
      reply(out, conn, k_engager, from, "engagerefused", c("engagerefused", {a(owner_)}));
      return true;
    }
    if (from != cfg_.console) owner_ = from;
    if (const auto st = int_arg(p, 1); st && *st > 0) step_ms_ = *st;
    else if (p.is("engage", 2))
      note(out, conn, NoteKind::bad_payload, "engage's STEPTIME is " + print(p.args[1]) + "; expected milliseconds > 0 (kept " + std::to_string(step_ms_) + ")");
    reply(out, conn, k_engager, from, "engagedone", c("engagedone", {a(owner_.empty() ? from : owner_)}));
    return true;
  }
  if (m.id == "disengage") {
    if (!want(MsgType::dispatch)) return true;
    owner_.clear();
    // the running engager emits alarm(disengaged), which stops a running plan
    if (running_ == Running::moverobot || running_ == Running::doplan) motion_.alarm();
    return true;
  }
  if (m.id == "getrobotstate") {
    if (!want(MsgType::request)) return true;
    robotstate(out, conn, from);
    return true;
  }
  if (m.id == "getenvmap") {
    if (!want(MsgType::request)) return true;
    std::string rows;
    for (const auto& r : motion_.map_rows()) {
      if (!rows.empty()) rows += '@';
      rows += r;
    }
    reply(out, conn, k_robotpos, from, "envmap", c("envmap", {Term::quoted(rows)}));
    return true;
  }
  if (m.id == "moverobot") {
    if (!want(MsgType::request)) return true;
    if (!is_owner(from)) {
      reply(out, conn, k_robotpos, from, "moverobotfailed", c("moverobotfailed", {a("none"), a("youarenotowner")}));
      return true;
    }
    const auto x = int_arg(p, 0), y = int_arg(p, 1);
    if (!p.is("moverobot", 2) || !x || !y) {
      note(out, conn, NoteKind::bad_payload, "moverobot's payload is " + print(p) + "; expected moverobot(X,Y) with integer cell coordinates");
      reply(out, conn, k_robotpos, from, "moverobotfailed", c("moverobotfailed", {a("n"), a("badrequest")}));
      return true;
    }
    const GridCell target{*x, *y};
    const CellKind k = motion_.cell(target);
    if (k == CellKind::outside) {
      const auto rows = motion_.map_rows();
      note(out, conn, NoteKind::bad_payload, "moverobot(" + std::to_string(*x) + "," + std::to_string(*y) + ") is outside the map (" +
                                                 std::to_string(rows.empty() ? 0 : rows.front().size()) + " columns x " +
                                                 std::to_string(rows.size()) + " rows, from 0)");
      reply(out, conn, k_robotpos, from, "moverobotfailed", c("moverobotfailed", {a("n"), a("badrequest")}));
      return true;
    }
    if (k == CellKind::obstacle || motion_.pose().cell == target) {
      // the running one answers a target on an obstacle at once, without moving
      reply(out, conn, k_robotpos, from, "moverobotdone", c("moverobotdone", {a("ok")}));
      robotstate(out, conn, from);
      return true;
    }
    running_ = Running::moverobot;
    req_conn_ = conn;
    req_from_ = from;
    motion_.start_moverobot(target, step_ms_);
    return true;
  }
  if (m.id == "doplan") {
    if (!want(MsgType::request)) return true;
    if (!is_owner(from)) {
      reply(out, conn, k_planexec, from, "doplanfailed", c("doplanfailed", {a("youarenotowner")}));
      return true;
    }
    const auto moves = p.is("doplan", 2) ? plan_moves(p.args[0]) : std::nullopt;
    const auto st = int_arg(p, 1);
    if (!moves || !st || *st <= 0) {
      note(out, conn, NoteKind::bad_payload, "doplan's payload is " + print(p) + "; expected doplan(PLAN,STEPTIME), PLAN like wwl or [w,w,l] over w s l r, STEPTIME ms > 0");
      reply(out, conn, k_planexec, from, "doplanfailed", c("doplanfailed", {a("badrequest")}));
      return true;
    }
    if (moves->empty()) {
      reply(out, conn, k_planexec, from, "doplandone", c("doplandone", {Term::quoted("")}));
      return true;
    }
    running_ = Running::doplan;
    req_conn_ = conn;
    req_from_ = from;
    plan_text_ = *moves;
    motion_.start_plan(*moves, *st);
    return true;
  }
  if (m.id == "step") {
    if (!want(MsgType::request)) return true;
    if (!is_owner(from)) {
      reply(out, conn, "basicrobot", from, "stepfailed", c("stepfailed", {n(0), a("youarenotowner")}));
      return true;
    }
    const auto t = int_arg(p, 0);
    if (!p.is("step", 1) || !t || *t <= 0) {
      note(out, conn, NoteKind::bad_payload, "step's payload is " + print(p) + "; expected step(TIME), TIME in ms > 0");
      reply(out, conn, "basicrobot", from, "stepfailed", c("stepfailed", {n(0), a("badrequest")}));
      return true;
    }
    running_ = Running::step;
    req_conn_ = conn;
    req_from_ = from;
    step_req_ms_ = *t;
    motion_.start_step(*t);
    return true;
  }
  if (m.id == "cmd") {
    if (!want(MsgType::dispatch)) return true;
    if (!is_owner(from)) {
      note(out, conn, NoteKind::not_owner, "cmd from " + from + " ignored: " + (owner_.empty() ? "nobody" : owner_) + " owns the robot");
      return true;
    }
    const std::string mv = arg_name(p, 0);
    if (!p.is("cmd", 1) || mv.size() != 1 || std::string_view("wsadlrhp").find(mv[0]) == std::string_view::npos) {
      note(out, conn, NoteKind::bad_payload, "cmd's payload is " + print(p) + "; expected cmd(M), M one of w s a d l r h p");
      return true;
    }
    motion_.command(mv[0]);
    return true;
  }
  if (m.id == "setrobotstate") {
    if (!want(MsgType::dispatch)) return true;
    if (!is_owner(from)) {
      note(out, conn, NoteKind::not_owner, "setrobotstate from " + from + " ignored: " + (owner_.empty() ? "nobody" : owner_) + " owns the robot");
      return true;
    }
    const auto x = int_arg(p, 0), y = int_arg(p, 1);
    if (!p.is("setpos", 3) || !x || !y) {
      note(out, conn, NoteKind::bad_payload, "setrobotstate's payload is " + print(p) + "; expected setpos(X,Y,D), D one of u d l r");
      return true;
    }
    const std::string d = arg_name(p, 2);
    // as the running planner: u l r name a heading, anything else means down
    const Dir dir = d == "u" ? Dir::up : d == "l" ? Dir::left : d == "r" ? Dir::right : Dir::down;
    motion_.set_pose({{*x, *y}, dir});
    return true;
  }
  if (m.id == "setdirection") {
    if (!want(MsgType::dispatch)) return true;
    if (!is_owner(from)) {
      note(out, conn, NoteKind::not_owner, "setdirection from " + from + " ignored: " + (owner_.empty() ? "nobody" : owner_) + " owns the robot");
      return true;
    }
    const std::string d = arg_name(p, 0);
    const std::optional<Dir> dir = sim::dir_from_string(d);  // the one spelling of the headings
    if (!p.is("dir", 1) || !dir) {
      note(out, conn, NoteKind::bad_payload, "setdirection's payload is " + print(p) + "; expected dir(D), D one of up down left right");
      return true;
    }
    // already facing it: nothing to do (the running one's planner gets an empty plan and dies)
    if (*dir == motion_.pose().dir) return true;
    running_ = Running::turn;
    req_conn_ = conn;
    req_from_ = from;
    motion_.start_turn(*dir);
    return true;
  }
  note(out, conn, NoteKind::unhandled,
       m.id + " is not a message of basicrobot24 (it takes engage disengage cmd step doplan moverobot getrobotstate getenvmap setrobotstate setdirection alarm); dropped");
  return true;
}

void BasicRobot24::motion_ended(const MotionEnd& end, Output& out) {
  const Running r = running_;
  running_ = Running::none;
  const std::uint64_t conn = req_conn_;
  const std::string to = req_from_;
  // an alarm that came when the plan was already on its last move: the plan is done anyway
  const bool ok = end.cause == EndCause::done || (end.cause == EndCause::alarm && end.todo.empty());
  switch (r) {
    case Running::moverobot:
      if (ok) {
        reply(out, conn, k_robotpos, to, "moverobotdone", c("moverobotdone", {a("ok")}));
        robotstate(out, conn, to);
      } else {
        reply(out, conn, k_robotpos, to, "moverobotfailed", c("moverobotfailed", {a(or_n(end.done)), a(or_n(end.todo))}));
      }
      break;
    case Running::doplan:
      if (ok) reply(out, conn, k_planexec, to, "doplandone", c("doplandone", {a(plan_text_)}));
      else reply(out, conn, k_planexec, to, "doplanfailed", c("doplanfailed", {a(or_n(end.todo))}));
      break;
    case Running::step:
      if (end.cause == EndCause::done) reply(out, conn, "basicrobot", to, "stepdone", c("stepdone", {n(step_req_ms_)}));
      else reply(out, conn, "basicrobot", to, "stepfailed", c("stepfailed", {n(end.duration_ms), a("obst")}));
      break;
    case Running::turn:
    case Running::none: break;
  }
  run_waiting(out);
}

void BasicRobot24::run_waiting(Output& out) {
  while (running_ == Running::none && !waiting_.empty()) {
    Pending p = std::move(waiting_.front());
    waiting_.pop_front();
    dispatch_now(p.msg, p.conn, out);
  }
}

}  // namespace cargotwin::wire
