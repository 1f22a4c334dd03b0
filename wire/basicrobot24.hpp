#pragma once
// basicrobot24's context logic (context ctxbasicrobot, port 8020), as a socket-free state machine:
// what the course's basicrobot24 answers, with the same reply names, payloads and answering actors
// (engager, robotpos, planexec, basicrobot), and its owner rules. The robot's motion is behind
// Motion, so that the same logic drives a timed fake (tests, wire_basicrobot_demo) or the twin's
// physical robot.
//
// inputs : handle(msg, conn): a QakMsg that came in on connection `conn` (to RECEIVER basicrobot,
//          or an event); motion_ended(end): the backend's report that the motion it was told to
//          start has ended.
// outputs: into Output: replies (each with the connection to write it on: the one that carried the
//          request), and notes (wire_error-like diagnostics: a payload that does not parse, a
//          message it does not handle, an ignored non-owner dispatch), each with a reason text.
// rules  : (docs/QAK-WIRE.md has the full table)
//   - the owner is the SENDER of `engage` (its OWNER argument is ignored); `engage` by the owner
//     again is accepted; by another while engaged: engagerefused(CURRENTOWNER). The console name
//     gui23xyz9526 passes every owner check without engaging. `disengage` is not checked; it also
//     stops a running plan like an alarm (the real engager emits alarm(disengaged)).
//   - moverobot(X,Y): moverobotdone(ok) then, as the running one does, robotstate(pos(X,Y),DIR);
//     moverobotfailed(PLANDONE,PLANTODO) ("n" for nothing done); not owner:
//     moverobotfailed(none,youarenotowner). A target on an obstacle cell, or the cell the robot is
//     on, is answered moverobotdone(ok) at once without moving (the running one does so).
//   - doplan(PLAN,STEPTIME): doplandone(PLAN) / doplanfailed(TODO) / doplanfailed(youarenotowner).
//   - step(T): stepdone(T) / stepfailed(DURATION,obst); not owner: stepfailed(0,youarenotowner).
//   - getrobotstate: robotstate(pos(X,Y),DIR), DIR in UP DOWN LEFT RIGHT; getenvmap:
//     envmap('ROW@ROW...'). No owner check.
//   - setrobotstate setpos(X,Y,D), D in u d l r (anything else: down); setdirection dir(D), D in
//     up down left right: owner only, no reply; setdirection to the direction the robot already
//     faces is a no-op (the running one crashes on it: an empty plan).
//   - alarm (event): the running moverobot / doplan stops after its current move and fails.
//   - one motion at a time: a motion request (moverobot, doplan, step, cmd, setrobotstate,
//     setdirection) that comes while one runs waits its turn (a QAK actor keeps the messages its
//     state does not handle: discardMsg Off); getrobotstate/getenvmap wait while a moverobot or a
//     setdirection runs (robotpos is busy then), else they are answered at once.
//   - a malformed payload (moverobot(a,b)) is answered with the failure reply and the reason
//     `badrequest` and a note; the running one would throw in its Kotlin code.
// SEQ of replies: this context's own counter, from 1.
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "sim/grid.hpp"
#include "wire/qak.hpp"

namespace cargotwin::wire {

// the robot's cell (x the column, y the row of the planner's map) and heading: the grid's own
// types (sim/grid.hpp), the same the planner and the hold use
using sim::Dir;
using sim::GridCell;
std::string_view robotstate_word(Dir d);  // as robotstate writes it: UP DOWN LEFT RIGHT

struct RobotPose {
  GridCell cell;
  Dir dir = Dir::down;
};

enum class CellKind { free, obstacle, outside };

// how a motion ended
enum class EndCause { done, obstacle, alarm, fault };
struct MotionEnd {
  EndCause cause = EndCause::done;
  std::string done;  // moves done, over w l r (as the plan was written); "" when nothing
  std::string todo;  // moves not done
  int duration_ms = 0;  // step: how long it ran
};

// The robot's motion, as the state machine commands it. Each start_* begins one motion; the
// backend reports its end exactly once, through BasicRobot24::motion_ended.
class Motion {
 public:
  virtual ~Motion() = default;
  virtual RobotPose pose() const = 0;
  virtual CellKind cell(GridCell c) const = 0;
  virtual std::vector<std::string> map_rows() const = 0;  // the planner's map, one string a row
  // go to a cell by the planner's shortest plan; done/todo are moves over w l r
  virtual void start_moverobot(GridCell target, int step_ms) = 0;
  // execute a plan of moves w (one cell forward), s (one back), l, r (90 deg turns)
  virtual void start_plan(const std::string& moves, int step_ms) = 0;
  virtual void start_step(int ms) = 0;  // forward for ms; an obstacle ends it failed
  virtual void start_turn(Dir to) = 0;
  virtual void command(char move) = 0;  // cmd(M): w s a d l r h p, no report
  virtual void set_pose(RobotPose p) = 0;  // setrobotstate: what the planner believes
  // stop the running moverobot / plan after its current move (it then ends with cause alarm)
  virtual void alarm() = 0;
};

struct Reply {
  std::uint64_t conn = 0;  // the connection that carried the request
  QakMsg msg;
};

enum class NoteKind { bad_payload, unhandled, wrong_type, not_owner, queue_full };
std::string_view to_string(NoteKind k);
struct Note {
  std::uint64_t conn = 0;
  NoteKind kind = NoteKind::unhandled;
  std::string text;
};

struct Output {
  std::vector<Reply> replies;
  std::vector<Note> notes;
};

struct BasicRobot24Config {
  std::string actor = "basicrobot";
  std::string console = "gui23xyz9526";  // passes every owner check
  int default_step_ms = 330;              // before any engage sets one
  std::size_t max_waiting = 256;          // motion requests waiting their turn; more are refused
};

class BasicRobot24 {
 public:
  explicit BasicRobot24(Motion& motion, BasicRobot24Config cfg = {});

  void handle(const QakMsg& m, std::uint64_t conn, Output& out);
  void motion_ended(const MotionEnd& end, Output& out);

  const std::string& owner() const { return owner_; }  // "" when not engaged
  int step_ms() const { return step_ms_; }
  bool busy() const { return running_ != Running::none; }
  std::size_t waiting() const { return waiting_.size(); }

 private:
  enum class Running { none, moverobot, doplan, step, turn };
  struct Pending {
    QakMsg msg;
    std::uint64_t conn;
  };
  bool is_owner(const std::string& who) const { return who == cfg_.console || (!owner_.empty() && who == owner_); }
  void reply(Output& out, std::uint64_t conn, std::string answerer, const std::string& to, const std::string& id, Term payload);
  void note(Output& out, std::uint64_t conn, NoteKind k, std::string text);
  // handle now (false: it must wait for the running motion)
  bool dispatch_now(const QakMsg& m, std::uint64_t conn, Output& out);
  void run_waiting(Output& out);
  void robotstate(Output& out, std::uint64_t conn, const std::string& to);

  Motion& motion_;
  BasicRobot24Config cfg_;
  std::string owner_;
  int step_ms_;
  std::int64_t seq_ = 0;
  Running running_ = Running::none;
  std::uint64_t req_conn_ = 0;
  std::string req_from_;
  std::string plan_text_;  // doplan: the plan as the request wrote it (doplandone echoes it)
  int step_req_ms_ = 0;
  std::deque<Pending> waiting_;
};

}  // namespace cargotwin::wire
