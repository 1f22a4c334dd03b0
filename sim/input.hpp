#pragma once
// The input layer: every file and document a user writes (a scenario, a layout, a products file)
// is read and checked through this one layer, so that every mistake is reported the same way:
// where (file and JSON pointer), what is wrong, what is allowed.
//
// InputError : the one error type of bad input; what() is "FILE: POINTER: what is wrong; allowed: ...".
// text level : read_text_file (bounded, regular files only) and parse_json_text (line/column of a
//              syntax error, a key repeated in one object refused, nesting bounded).
// value level: InputChecker walks a parsed document: required keys, unknown keys refused with the
//              list of allowed ones (and a "did you mean"), types, number ranges, closed sets of
//              words and enums, grid cells and headings. Parsers (hold/layout.cpp,
//              scenarios/scenario.cpp) derive from it and add the checks of their own format.
#include <climits>
#include <cmath>
#include <initializer_list>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sim/grid.hpp"

namespace cargotwin::sim {

// An error in the user's input. file may be empty for inline data; pointer is a JSON pointer.
struct InputError : std::runtime_error {
  InputError(std::string file, std::string pointer, std::string what_is_wrong)
      : std::runtime_error(format(file, pointer, what_is_wrong)), file(std::move(file)),
        pointer(std::move(pointer)), problem(std::move(what_is_wrong)) {}
  std::string file, pointer, problem;
  static std::string format(const std::string& f, const std::string& p, const std::string& w) {
    return (f.empty() ? std::string("<inline>") : f) + ": " + (p.empty() ? std::string("/") : p) + ": " + w;
  }
};

// --- helpers for messages ----------------------------------------------------------------------
// the allowed name closest to `word` (edit distance, case-insensitive), or "" when none is close
std::string did_you_mean(const std::string& word, const std::vector<std::string>& allowed);
// " (did you mean \"X\"?); allowed: A, B, C" for a word `got` that is not among `allowed`
std::string one_of_message(const std::string& got, const std::vector<std::string>& allowed);
// throws InputError at pointer/KEY for the first key of `obj` not in `allowed` (with a hint)
// (`context`, e.g. " for do \"request_load\"", is added after the key in the message)
void reject_unknown_keys(const nlohmann::json& obj, const std::vector<std::string>& allowed,
                         const std::string& file, const std::string& pointer, const std::string& context = "");
// a short rendering of a value for "got ..." in messages: a string quoted, others as JSON (cut)
std::string describe_json(const nlohmann::json& v);
// "a/b" -> "a~1b": one reference token of a JSON pointer
std::string pointer_token(const std::string& key);
std::string join(const std::vector<std::string>& v, const std::string& sep = ", ");
// a number as a person writes it: 240, 0.8, 1000000
std::string num_text(double v);
std::string cell_text(GridCell c);  // "[x, y]"
// an integer, possibly written as a float with no fraction (2.0)
bool integral(const nlohmann::json& v);

// --- text level ---------------------------------------------------------------------------------
// parse JSON text; a syntax error or a key repeated in one object is an InputError (line, column)
nlohmann::json parse_json_text(const std::string& text, const std::string& file);
// read a whole file; a missing/unreadable file is InputError(referer, pointer, ...) naming the path
std::string read_text_file(const std::string& path, const std::string& referer, const std::string& pointer);

// --- value level --------------------------------------------------------------------------------
// Checks of one value each, named by a JSON pointer relative to `prefix` (where the checked
// document sits inside `file`: "" for a file of its own, "/layout" for a layout inline in a
// scenario). Each returns the value it checked or throws InputError(file, prefix + pointer, ...).
class InputChecker {
 public:
  explicit InputChecker(std::string file, std::string prefix = "") : file(std::move(file)), prefix(std::move(prefix)) {}
  std::string file, prefix;

  [[noreturn]] void fail(const std::string& ptr, const std::string& what) const;
  // obj[key], or "missing required key \"KEY\" (WHAT)" at ptr
  const nlohmann::json& need(const nlohmann::json& obj, const std::string& key, const std::string& ptr,
                             const std::string& what = "") const;
  // every key of obj is in `allowed` (see reject_unknown_keys)
  void keys(const nlohmann::json& obj, const std::vector<std::string>& allowed, const std::string& ptr,
            const std::string& context = "") const;
  void object(const nlohmann::json& v, const std::string& ptr, const std::string& what) const;
  std::string string(const nlohmann::json& v, const std::string& ptr, bool non_empty = true) const;
  bool boolean(const nlohmann::json& v, const std::string& ptr) const;
  // a finite number in [min, max] (min excluded when min_exclusive)
  double number(const nlohmann::json& v, const std::string& ptr, double min, bool min_exclusive,
                double max = HUGE_VAL) const;
  long long integer(const nlohmann::json& v, const std::string& ptr, long long min, long long max = LLONG_MAX) const;
  // a string among `allowed`
  std::string choice(const nlohmann::json& v, const std::string& ptr, const std::vector<std::string>& allowed) const;
  // an enum's value by its name (to_string(E), found by ADL), among `values` in the order listed
  template <class E>
  E choice_of(const nlohmann::json& v, const std::string& ptr, std::initializer_list<E> values) const {
    std::vector<std::string> names;
    for (E e : values) names.emplace_back(to_string(e));
    const std::string s = choice(v, ptr, names);
    for (E e : values)
      if (s == to_string(e)) return e;
    return *values.begin();  // not reached: choice refused any other word
  }
  // a cell [x, y] of two integers; any grid's (|x|, |y| <= 1e6), not checked against one
  GridCell cell(const nlohmann::json& v, const std::string& ptr) const;
  // a heading: up, down, left, right
  Dir heading(const nlohmann::json& v, const std::string& ptr) const;
};

}  // namespace cargotwin::sim
