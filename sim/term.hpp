#pragma once
// Message payloads in the original framework's Prolog-like form: functor(arg,arg,...).
// parse_term("slot(SLOT1)") -> {functor "slot", args {"SLOT1"}}; nested terms stay as text in args
// ("moverobotfailed(a(1),b)" -> args {"a(1)", "b"}). A bare atom "ok" -> {functor "ok", no args}.
// Malformed text (unbalanced parentheses, empty functor) gives std::nullopt, never throws.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace cargotwin::sim {

struct Term {
  std::string functor;
  std::vector<std::string> args;
};

std::optional<Term> parse_term(std::string_view text);
std::string make_term(std::string_view functor, const std::vector<std::string>& args);
// the first argument of a payload, or "" if there is none
std::string first_arg(std::string_view payload);

}  // namespace cargotwin::sim
