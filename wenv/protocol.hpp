#pragma once
// The WEnv wire (the course's virtual robot environment, docs/WENV.md): the commands a client sends
// and the status strings the environment answers, exactly as WEnv writes them. No sockets here: the
// executor (executor.hpp) and the tests use it directly.
//
// command : {"robotmove":"M","time":T}, M in moveForward moveBackward turnLeft turnRight alarm,
//           T in ms as a number or a numeric string; -1 = until an alarm. An alarm's time is ignored
//           (basicrobot24 sends "10"). A move's T must be -1 or 0..max_time_ms.
// answers : JSON strings with string booleans, e.g. {"endmove":"true","move":"moveForward"}.
#include <optional>
#include <string>
#include <string_view>

namespace cargotwin::wenv {

enum class MoveKind { moveForward, moveBackward, turnLeft, turnRight, alarm };
const char* to_string(MoveKind k);

// the longest move a client may ask for: 10 minutes (the hold is a few metres long; a longer move is
// a mistake, and an unbounded one is what -1 is for)
inline constexpr long long max_time_ms = 600000;
// the longest command text accepted (basicrobot24's are under 50 bytes)
inline constexpr std::size_t max_command_bytes = 4096;

struct MoveCommand {
  MoveKind kind = MoveKind::alarm;
  long long time_ms = 0;  // -1 = until an alarm
};

// a command, or why it is not one (for the log: where, what is wrong, what is allowed)
struct Parsed {
  std::optional<MoveCommand> cmd;
  std::string error;
};
Parsed parse_command(std::string_view text);

// the status messages of WEnv, byte for byte
std::string endmove_done(MoveKind k);                          // {"endmove":"true","move":"M"}
std::string collision(MoveKind k, const std::string& target);  // {"collision":"M","target":"T"}
std::string endmove_collision(MoveKind k);                     // {"endmove":"false","move":"M-collision"}
std::string endmove_interrupted(MoveKind k);                   // {"endmove":"false","move":"M-interrupted"}
std::string notallowed_async(MoveKind k);                      // {"endmove":"false","move":"M_notallowed (asynch)"}
std::string notallowed_http(MoveKind k);                       // {"endmove":"notallowed","move":"M"}
std::string halt_answer(bool something_ran);                   // {"endmove":"true","move":"halt"|"haltnoop"}
std::string json_error();                                      // {"endmove":"JSON error","move":"unknown"}
std::string sonar_message(const std::string& name, long long distance, const std::string& axis);

}  // namespace cargotwin::wenv
