#pragma once
// The QAK line codec: one message per line, `msg(MSGID,MSGTYPE,SENDER,RECEIVER,CONTENT,SEQNUM)`,
// as the course's QAK contexts write and read it over TCP (docs/QAK-WIRE.md).
//
// inputs : a line as it came off a socket (without its '\n'; a trailing '\r' is accepted), or a
//          payload text such as `moverobot(4,3)`.
// outputs: a QakMsg / Term, or a ParseError whose reason names what is wrong, where (the column,
//          from 1) and what is allowed. These become `wire_error` log entries; nothing throws.
// grammar: a Prolog term, the subset the QAK library writes and course clients send:
//            term    := compound | list | atom | quoted | variable | number
//            compound:= atom '(' term {',' term} ')'     (no space between the name and '(')
//            list    := '[' [term {',' term}] ']'
//            atom    := [a-z][A-Za-z0-9_]*
//            quoted  := ' chars '      (\' is a quote, \\ a backslash; any other backslash is
//                                          kept as written, so JSON's \" and \n survive; no
//                                          control bytes but tab: a line is printable text)
//            variable:= [A-Z_][A-Za-z0-9_]*  (allowed inside CONTENT: basicrobot24 sends
//                                             robotstate(pos(1,2),RIGHT); never as a name)
//            number  := ['-'] digits ['.' digits]   (integers must fit in 64 bits)
//          Spaces and tabs are allowed around every argument and around the whole line; nothing
//          else may follow the closing ')'. Nesting deeper than max_depth is refused (a hostile
//          line must not exhaust the stack).
// printer: the library's own form: no spaces, quoted atoms re-escaped; print(parse(x)) parses to
//          the same term (the fuzz target checks this).
#include <cstdint>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "sim/bus.hpp"

namespace cargotwin::wire {

using sim::MsgType;

struct Term {
  enum class Kind { atom, quoted, variable, integer, real, list, compound };
  Kind kind = Kind::atom;
  std::string text;          // atom / variable name, functor of a compound, decoded quoted text,
                             // the digits of a number as written
  std::int64_t integer = 0;  // Kind::integer
  std::vector<Term> args;    // compound arguments / list elements

  static Term atom(std::string name);       // a lower-case word, printed as is
  static Term variable(std::string name);   // an upper-case word (UP, RIGHT), printed as is
  static Term quoted(std::string text);     // any text, printed between quotes
  static Term number(std::int64_t v);
  static Term compound(std::string functor, std::vector<Term> args);

  // an atom `name`, or a compound `name(...)` with `arity` arguments (arity -1: any)
  bool is(std::string_view name, int arity = -1) const;
  bool is_int() const { return kind == Kind::integer; }
  // the text of an atom, a quoted atom or a variable ("" for anything else)
  std::string name_text() const;
  bool operator==(const Term&) const = default;
};

enum class ParseErrorKind {
  empty,          // nothing but blanks
  syntax,         // not a term of the grammar above
  too_deep,       // nesting deeper than max_depth
  not_msg,        // a term, but not msg(...) with 6 arguments
  bad_name,       // MSGID / SENDER / RECEIVER is not a lower-case atom
  bad_type,       // MSGTYPE is not dispatch / request / reply / event
  bad_seqnum,     // SEQNUM is not an integer
  trailing,       // text after the closing ')'
};
std::string_view to_string(ParseErrorKind k);

struct ParseError {
  ParseErrorKind kind = ParseErrorKind::syntax;
  std::size_t column = 0;  // 1-based position in the line where the problem was found
  std::string reason;      // what is wrong and what is allowed
};

template <class T>
using Parsed = std::variant<T, ParseError>;

inline constexpr int max_depth = 64;

// a whole text as one term (blanks around it allowed)
Parsed<Term> parse_term(std::string_view text);
std::string print(const Term& t);

struct QakMsg {
  std::string id;      // MSGID, e.g. "moverobot" (for a reply: the reply's name, "moverobotdone")
  MsgType type = MsgType::dispatch;
  std::string sender;
  std::string receiver;  // "none" for events
  Term content;
  std::int64_t seq = 0;
  bool operator==(const QakMsg&) const = default;
};

// one line off the wire (without '\n'; a trailing '\r' is dropped)
Parsed<QakMsg> parse_line(std::string_view line);
// the library's form, without the newline
std::string print(const QakMsg& m);

// MSGTYPE names
std::string_view type_name(MsgType t);

}  // namespace cargotwin::wire
