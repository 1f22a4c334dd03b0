// fuzz target: QAK lines off the wire (wire::parse_line), and what basicrobot24's context logic
// does with the ones that parse.
// Each input line is one line as a socket would deliver it. Checked on the way: parsing never
// throws or crashes; a line that parses prints in the library's form, and that form parses back
// to the same message and prints the same (a fixed point); a parse error has a reason and a
// column inside the line. The messages that parse go to wire::BasicRobot24 over a stub motion
// that ends every motion at the next line (done, or failed when the line count is odd), so
// sequences (engage, moves, alarms, queued requests) are explored; every reply it writes must
// itself be a line that parses.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "wire/basicrobot24.hpp"
#include "wire/qak.hpp"

namespace {

using namespace cargotwin::wire;

class StubMotion final : public Motion {
 public:
  RobotPose pose() const override { return pose_; }
  CellKind cell(GridCell c) const override {
    if (c.x < 0 || c.y < 0 || c.x >= 6 || c.y >= 5) return CellKind::outside;
    return c.x == 3 && c.y == 1 ? CellKind::obstacle : CellKind::free;
  }
  std::vector<std::string> map_rows() const override { return std::vector<std::string>(5, "111111"); }
  void start_moverobot(GridCell t, int) override { begin(); target_ = t; }
  void start_plan(const std::string&, int) override { begin(); }
  void start_step(int) override { begin(); }
  void start_turn(Dir d) override { begin(); pose_.dir = d; }
  void command(char) override {}
  void set_pose(RobotPose p) override { pose_ = p; }
  void alarm() override { alarmed_ = true; }
  bool running = false;
  bool alarmed_ = false;
  GridCell target_;

 private:
  void begin() {
    if (running) __builtin_trap();  // the state machine must never start a second motion
    running = true;
    alarmed_ = false;
  }
  RobotPose pose_;
};

void check_reply(const QakMsg& m) {
  const std::string s = print(m);
  const auto p = parse_line(s);
  if (!std::holds_alternative<QakMsg>(p) || !(std::get<QakMsg>(p) == m)) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> lines;
  std::size_t start = 0;
  while (start <= text.size() && lines.size() < 64) {
    const auto nl = text.find('\n', start);
    lines.push_back(text.substr(start, nl == std::string::npos ? std::string::npos : nl - start));
    if (nl == std::string::npos) break;
    start = nl + 1;
  }
  // the whole input as one term too (payloads are parsed apart from lines)
  const auto whole = parse_term(text);
  if (const auto* t = std::get_if<Term>(&whole)) {
    const auto again = parse_term(print(*t));
    if (!std::holds_alternative<Term>(again) || !(std::get<Term>(again) == *t)) __builtin_trap();
  }

  StubMotion motion;
  BasicRobot24 br(motion);
  std::size_t n = 0;
  for (const auto& line : lines) {
    ++n;
    Output out;
    if (motion.running) {
      motion.running = false;
      MotionEnd e;
      e.cause = n % 2 ? EndCause::obstacle : (motion.alarmed_ ? EndCause::alarm : EndCause::done);
      e.done = "w";
      e.todo = e.cause == EndCause::done ? "" : "wl";
      br.motion_ended(e, out);
    }
    const auto p = parse_line(line);
    if (const auto* e = std::get_if<ParseError>(&p)) {
      if (e->reason.empty() || e->column == 0 || e->column > line.size() + 1) __builtin_trap();
    } else {
      const QakMsg& m = std::get<QakMsg>(p);
      const std::string printed = print(m);
      const auto again = parse_line(printed);
      if (!std::holds_alternative<QakMsg>(again)) __builtin_trap();
      if (!(std::get<QakMsg>(again) == m) || print(std::get<QakMsg>(again)) != printed) __builtin_trap();
      br.handle(m, n, out);
    }
    for (const auto& r : out.replies) check_reply(r.msg);
    for (const auto& note : out.notes)
      if (note.text.empty()) __builtin_trap();
  }
  return 0;
}
