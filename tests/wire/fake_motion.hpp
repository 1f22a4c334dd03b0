#pragma once
// A timed fake of the robot's motion for basicrobot24's state machine (tests and
// wire_basicrobot_demo): no physics; the robot's cell and heading change move by move, each move
// taking its time (a cell: the step time; a turn: turn_s). Plans come from the project's planner
// (robot::plan), so moverobot's done/todo strings are the ones the twin's robot would use.
// The caller advances time with advance(t); a motion's end is returned from there, never from a
// start_* call (the state machine's contract).
#include <optional>
#include <string>
#include <vector>

#include "robot/planner.hpp"
#include "wire/basicrobot24.hpp"

namespace cargotwin::wire::testing {

// a cols x rows map, every cell free but the given obstacles
inline robot::GridMap make_map(int cols, int rows, const std::vector<robot::GridCell>& obstacles = {}) {
  robot::GridMap m;
  m.cols = cols;
  m.rows = rows;
  m.free.assign(static_cast<std::size_t>(cols * rows), true);
  for (const auto& o : obstacles) m.free[static_cast<std::size_t>(o.y * cols + o.x)] = false;
  return m;
}

class FakeMotion final : public Motion {
 public:
  explicit FakeMotion(robot::GridMap map, RobotPose start = {}, double turn_s = 0.3) : map_(std::move(map)), pose_(start), turn_s_(turn_s) {}

  // the time now, s (set by advance; a start_* begins at this time)
  double now() const { return t_; }
  // something appears in a cell (the planner does not know it: a move into it fails, obst)
  void block(robot::GridCell c) { blocked_.push_back(c); }
  const std::vector<char>& commands() const { return commands_; }
  bool running() const { return kind_ != Kind::none || pending_end_.has_value(); }
  int started() const { return started_; }  // motions started so far

  // advance to time t; the end of the running motion when it ended by then
  std::optional<MotionEnd> advance(double t) {
    t_ = t;
    if (pending_end_) {
      auto e = pending_end_;
      pending_end_.reset();
      return e;
    }
    while (kind_ != Kind::none && t_ >= move_end_) {
      const char mv = moves_[idx_];
      if (kind_ == Kind::step) {
        apply('w');
        return finish(EndCause::done);
      }
      apply(mv);
      done_ += mv;
      ++idx_;
      if (idx_ == moves_.size()) return finish(EndCause::done);
      if (alarm_) return finish(EndCause::alarm);
      if (!begin_move()) return finish(EndCause::obstacle);
    }
    return std::nullopt;
  }

  RobotPose pose() const override { return pose_; }
  CellKind cell(GridCell c) const override {
    if (c.x < 0 || c.y < 0 || c.x >= map_.cols || c.y >= map_.rows) return CellKind::outside;
    return map_.is_free({c.x, c.y}) ? CellKind::free : CellKind::obstacle;
  }
  std::vector<std::string> map_rows() const override {
    std::vector<std::string> rows;
    for (int y = 0; y < map_.rows; ++y) {
      std::string r;
      for (int x = 0; x < map_.cols; ++x) r += (pose_.cell == GridCell{x, y}) ? 'r' : map_.is_free({x, y}) ? '1' : 'X';
      rows.push_back(r);
    }
    return rows;
  }
  void start_moverobot(GridCell target, int step_ms) override {
    const auto p = robot::plan(map_, {pose_.cell.x, pose_.cell.y}, pose_.dir, {target.x, target.y});
    if (!p) {
      ++started_;
      pending_end_ = MotionEnd{EndCause::fault, "", "", 0};
      return;
    }
    start(Kind::plan, *p, step_ms);
  }
  void start_plan(const std::string& moves, int step_ms) override { start(Kind::plan, moves, step_ms); }
  void start_step(int ms) override { start(Kind::step, "w", ms); }
  void start_turn(Dir to) override {
    std::string moves;
    const robot::Dir d = pose_.dir;
    const robot::Dir target = to;
    if (robot::turn_left(d) == target) moves = "l";
    else if (robot::turn_right(d) == target) moves = "r";
    else moves = "ll";
    start(Kind::plan, moves, 0);
  }
  void command(char move) override { commands_.push_back(move); }
  void set_pose(RobotPose p) override { pose_ = p; }
  void alarm() override { alarm_ = true; }

 private:
  enum class Kind { none, plan, step };
  void start(Kind k, std::string moves, int step_ms) {
    ++started_;
    kind_ = k;
    moves_ = std::move(moves);
    idx_ = 0;
    done_.clear();
    alarm_ = false;
    step_s_ = step_ms / 1000.0;
    move_start_ = t_;
    if (moves_.empty()) pending_end_ = finish(EndCause::done);
    else if (!begin_move()) pending_end_ = finish(EndCause::obstacle);
  }
  // the cell a forward / backward move leads to
  robot::GridCell ahead(char mv) const {
    const robot::Dir d = pose_.dir;
    const int sgn = mv == 's' ? -1 : 1;
    return {pose_.cell.x + sgn * robot::dx(d), pose_.cell.y + sgn * robot::dy(d)};
  }
  bool free_cell(robot::GridCell c) const {
    if (!map_.is_free(c)) return false;
    for (const auto& b : blocked_)
      if (b == c) return false;
    return true;
  }
  // the current move starts at move_start_; false when it cannot (an obstacle ahead)
  bool begin_move() {
    const char mv = moves_[idx_];
    if ((mv == 'w' || mv == 's') && !free_cell(ahead(mv))) {
      // a step runs into the obstacle for half its time before it is stopped
      fail_ms_ = static_cast<int>(step_s_ * 500.0);
      return false;
    }
    move_end_ = move_start_ + ((mv == 'w' || mv == 's') ? step_s_ : turn_s_);
    move_start_ = move_end_;
    return true;
  }
  void apply(char mv) {
    const robot::Dir d = pose_.dir;
    if (mv == 'w' || mv == 's') {
      const auto c = ahead(mv);
      pose_.cell = {c.x, c.y};
    } else if (mv == 'l') {
      pose_.dir = robot::turn_left(d);
    } else if (mv == 'r') {
      pose_.dir = robot::turn_right(d);
    }
  }
  MotionEnd finish(EndCause cause) {
    MotionEnd e;
    e.cause = cause;
    e.done = done_;
    e.todo = idx_ < moves_.size() ? moves_.substr(idx_) : "";
    e.duration_ms = cause == EndCause::obstacle ? fail_ms_ : static_cast<int>(step_s_ * 1000.0);
    kind_ = Kind::none;
    alarm_ = false;
    return e;
  }

  robot::GridMap map_;
  RobotPose pose_;
  double turn_s_;
  double t_ = 0;
  Kind kind_ = Kind::none;
  std::string moves_, done_;
  std::size_t idx_ = 0;
  double step_s_ = 0.33, move_start_ = 0, move_end_ = 0;
  int fail_ms_ = 0;
  bool alarm_ = false;
  int started_ = 0;
  std::optional<MotionEnd> pending_end_;
  std::vector<char> commands_;
  std::vector<robot::GridCell> blocked_;
};

}  // namespace cargotwin::wire::testing
