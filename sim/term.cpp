#include "sim/term.hpp"

namespace cargotwin::sim {

std::optional<Term> parse_term(std::string_view s) {
  Term t;
  const auto open = s.find('(');
  if (open == std::string_view::npos) {
    if (s.empty() || s.find(')') != std::string_view::npos || s.find(',') != std::string_view::npos) return std::nullopt;
    t.functor = std::string(s);
    return t;
  }
  if (open == 0 || s.back() != ')') return std::nullopt;
  t.functor = std::string(s.substr(0, open));
  // split the inside on top-level commas
  int depth = 0;
  std::string cur;
  bool any = false;
  for (std::size_t i = open + 1; i + 1 < s.size(); ++i) {
    const char c = s[i];
    any = true;
    if (c == '(' || c == '[') ++depth;
    if (c == ')' || c == ']') {
      if (--depth < 0) return std::nullopt;
    }
    if (c == ',' && depth == 0) {
      t.args.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (depth != 0) return std::nullopt;
  if (any) t.args.push_back(cur);
  return t;
}

std::string make_term(std::string_view functor, const std::vector<std::string>& args) {
  std::string s(functor);
  s += '(';
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (i) s += ',';
    s += args[i];
  }
  s += ')';
  return s;
}

std::string first_arg(std::string_view payload) {
  auto t = parse_term(payload);
  if (!t || t->args.empty()) return "";
  return t->args.front();
}

}  // namespace cargotwin::sim
