#include "wire/qak.hpp"

#include <charconv>

namespace cargotwin::wire {

Term Term::atom(std::string name) {
  Term t;
  t.kind = Kind::atom;
  t.text = std::move(name);
  return t;
}
Term Term::variable(std::string name) {
  Term t;
  t.kind = Kind::variable;
  t.text = std::move(name);
  return t;
}
Term Term::quoted(std::string text) {
  Term t;
  t.kind = Kind::quoted;
  t.text = std::move(text);
  return t;
}
Term Term::number(std::int64_t v) {
  Term t;
  t.kind = Kind::integer;
  t.integer = v;
  t.text = std::to_string(v);
  return t;
}
Term Term::compound(std::string functor, std::vector<Term> args) {
  Term t;
  t.kind = args.empty() ? Kind::atom : Kind::compound;
  t.text = std::move(functor);
  t.args = std::move(args);
  return t;
}

bool Term::is(std::string_view name, int arity) const {
  if (text != name) return false;
  if (kind == Kind::atom) return arity <= 0;
  if (kind != Kind::compound) return false;
  return arity < 0 || static_cast<std::size_t>(arity) == args.size();
}

std::string Term::name_text() const {
  return kind == Kind::atom || kind == Kind::quoted || kind == Kind::variable ? text : std::string();
}

std::string_view to_string(ParseErrorKind k) {
  switch (k) {
    case ParseErrorKind::empty: return "empty";
    case ParseErrorKind::syntax: return "syntax";
    case ParseErrorKind::too_deep: return "too_deep";
    case ParseErrorKind::not_msg: return "not_msg";
    case ParseErrorKind::bad_name: return "bad_name";
    case ParseErrorKind::bad_type: return "bad_type";
    case ParseErrorKind::bad_seqnum: return "bad_seqnum";
    case ParseErrorKind::trailing: return "trailing";
  }
  return "syntax";
}

std::string_view type_name(MsgType t) { return sim::to_string(t); }

namespace {

bool is_lower(char c) { return c >= 'a' && c <= 'z'; }
bool is_upper(char c) { return (c >= 'A' && c <= 'Z') || c == '_'; }
bool is_digit(char c) { return c >= '0' && c <= '9'; }
bool is_alnum(char c) { return is_lower(c) || is_upper(c) || is_digit(c); }
bool is_blank(char c) { return c == ' ' || c == '\t'; }

// a character as the reason text shows it (control bytes as \xNN)
std::string shown(char c) {
  const auto u = static_cast<unsigned char>(c);
  if (u >= 0x20 && u < 0x7f) return std::string("'") + c + "'";
  static const char* hex = "0123456789abcdef";
  return std::string("byte \\x") + hex[u >> 4] + hex[u & 15];
}

// a name as a reason shows it: a hostile line's megabyte atom is cut
std::string clip(const std::string& s) { return s.size() <= 40 ? s : s.substr(0, 40) + "... (" + std::to_string(s.size()) + " characters)"; }

class Parser {
 public:
  explicit Parser(std::string_view s) : s_(s) {}

  // the whole text as one term
  Parsed<Term> whole() {
    skip();
    if (pos_ == s_.size()) return fail(ParseErrorKind::empty, "the line is empty; a message is msg(MSGID,MSGTYPE,SENDER,RECEIVER,CONTENT,SEQNUM)");
    Term t;
    if (!term(t, 0)) return err_;
    skip();
    if (pos_ != s_.size())
      return fail(ParseErrorKind::trailing, "unexpected " + shown(s_[pos_]) + " after the end of the term; nothing may follow its closing ')' but blanks");
    return t;
  }

 private:
  ParseError fail(ParseErrorKind k, std::string reason) {
    err_ = {k, pos_ + 1, std::move(reason)};
    return err_;
  }
  void skip() {
    while (pos_ < s_.size() && is_blank(s_[pos_])) ++pos_;
  }
  bool at_end() const { return pos_ >= s_.size(); }

  bool term(Term& out, int depth) {
    if (depth > max_depth) {
      fail(ParseErrorKind::too_deep, "terms nested deeper than " + std::to_string(max_depth) + " levels; a QAK payload is a small term");
      return false;
    }
    skip();
    if (at_end()) {
      fail(ParseErrorKind::syntax, "the line ends where a term was expected (an atom, a number, 'quoted', [list] or name(args))");
      return false;
    }
    const char c = s_[pos_];
    if (is_lower(c)) return name_term(out, depth);
    if (is_upper(c)) {
      const std::size_t start = pos_;
      while (!at_end() && is_alnum(s_[pos_])) ++pos_;
      out = Term{};
      out.kind = Term::Kind::variable;
      out.text = std::string(s_.substr(start, pos_ - start));
      if (!at_end() && s_[pos_] == '(') {
        pos_ = start;
        fail(ParseErrorKind::syntax, "'" + clip(out.text) + "(' : a name before '(' must start with a lower-case letter (an upper-case word is a Prolog variable)");
        return false;
      }
      return true;
    }
    if (is_digit(c) || c == '-') return number(out);
    if (c == '\'') return quoted(out);
    if (c == '[') return list(out, depth);
    fail(ParseErrorKind::syntax, "unexpected " + shown(c) + " where a term was expected (an atom, a number, 'quoted', [list] or name(args))");
    return false;
  }

  bool name_term(Term& out, int depth) {
    const std::size_t start = pos_;
    while (!at_end() && is_alnum(s_[pos_])) ++pos_;
    out = Term{};
    out.kind = Term::Kind::atom;
    out.text = std::string(s_.substr(start, pos_ - start));
    if (at_end() || s_[pos_] != '(') {
      // a blank and then '(' is a Prolog syntax error too (the name is an operator-less atom)
      std::size_t p = pos_;
      while (p < s_.size() && is_blank(s_[p])) ++p;
      if (p < s_.size() && s_[p] == '(') {
        pos_ = p;
        fail(ParseErrorKind::syntax, "a blank between '" + clip(out.text) + "' and '('; write " + clip(out.text) + "(...) with no space");
        return false;
      }
      return true;
    }
    ++pos_;  // '('
    out.kind = Term::Kind::compound;
    return args(out.args, ')', depth);
  }

  // arguments up to the closing bracket; at least one unless `close` is ']'
  bool args(std::vector<Term>& out, char close, int depth) {
    skip();
    if (close == ']' && !at_end() && s_[pos_] == ']') {
      ++pos_;
      return true;
    }
    for (;;) {
      Term a;
      if (!term(a, depth + 1)) return false;
      out.push_back(std::move(a));
      skip();
      if (at_end()) {
        fail(ParseErrorKind::syntax, std::string("the line ends inside a term: ',' or '") + close + "' expected");
        return false;
      }
      if (s_[pos_] == ',') {
        ++pos_;
        continue;
      }
      if (s_[pos_] == close) {
        ++pos_;
        return true;
      }
      fail(ParseErrorKind::syntax, "unexpected " + shown(s_[pos_]) + std::string(": ',' or '") + close + "' expected");
      return false;
    }
  }

  bool list(Term& out, int depth) {
    ++pos_;  // '['
    out = Term{};
    out.kind = Term::Kind::list;
    return args(out.args, ']', depth);
  }

  bool number(Term& out) {
    const std::size_t start = pos_;
    if (s_[pos_] == '-') ++pos_;
    if (at_end() || !is_digit(s_[pos_])) {
      fail(ParseErrorKind::syntax, "'-' must be followed by digits (a negative number, e.g. -3)");
      return false;
    }
    while (!at_end() && is_digit(s_[pos_])) ++pos_;
    bool real = false;
    if (pos_ + 1 < s_.size() && s_[pos_] == '.' && is_digit(s_[pos_ + 1])) {
      real = true;
      ++pos_;
      while (!at_end() && is_digit(s_[pos_])) ++pos_;
    }
    if (!at_end() && (is_alnum(s_[pos_]) || s_[pos_] == '.')) {
      fail(ParseErrorKind::syntax, "unexpected " + shown(s_[pos_]) + " inside a number; a number is digits, optionally with '-' and one '.'");
      return false;
    }
    out = Term{};
    out.text = std::string(s_.substr(start, pos_ - start));
    if (real) {
      out.kind = Term::Kind::real;
      return true;
    }
    out.kind = Term::Kind::integer;
    const auto r = std::from_chars(out.text.data(), out.text.data() + out.text.size(), out.integer);
    if (r.ec != std::errc()) {
      pos_ = start;
      fail(ParseErrorKind::syntax, "the integer " + clip(out.text) + " does not fit in 64 bits");
      return false;
    }
    out.text = std::to_string(out.integer);  // 007 and -0 are 7 and 0: one term, one printed form
    return true;
  }

  bool quoted(Term& out) {
    const std::size_t start = pos_;
    ++pos_;
    std::string text;
    for (;;) {
      if (at_end()) {
        pos_ = start;
        fail(ParseErrorKind::syntax, "a quoted atom is not closed; end it with ' (write a quote inside it as \\')");
        return false;
      }
      const char c = s_[pos_++];
      if (c == '\'') break;
      if (static_cast<unsigned char>(c) < 0x20 && c != '\t') {
        --pos_;
        fail(ParseErrorKind::syntax, "a control " + shown(c) + " inside a quoted atom; a line carries printable text (JSON's escapes such as \\n stay as written)");
        return false;
      }
      if (c == '\\' && !at_end() && (s_[pos_] == '\'' || s_[pos_] == '\\')) {
        text += s_[pos_++];
        continue;
      }
      text += c;
    }
    out = Term::quoted(std::move(text));
    return true;
  }

  std::string_view s_;
  std::size_t pos_ = 0;
  ParseError err_;
};

void print_to(const Term& t, std::string& s) {
  switch (t.kind) {
    case Term::Kind::atom:
    case Term::Kind::variable:
    case Term::Kind::real: s += t.text; return;
    case Term::Kind::integer: s += std::to_string(t.integer); return;
    case Term::Kind::quoted:
      s += '\'';
      // a backslash is doubled only where a reader would take it for an escape (before a quote,
      // a backslash, or the closing quote): JSON's \" and \n go out as they came in
      for (std::size_t i = 0; i < t.text.size(); ++i) {
        const char c = t.text[i];
        const char next = i + 1 < t.text.size() ? t.text[i + 1] : '\'';
        if (c == '\'') s += "\\'";
        else if (c == '\\' && (next == '\'' || next == '\\')) s += "\\\\";
        else s += c;
      }
      s += '\'';
      return;
    case Term::Kind::list:
    case Term::Kind::compound: {
      if (t.kind == Term::Kind::compound) s += t.text;
      s += t.kind == Term::Kind::list ? '[' : '(';
      for (std::size_t i = 0; i < t.args.size(); ++i) {
        if (i) s += ',';
        print_to(t.args[i], s);
      }
      s += t.kind == Term::Kind::list ? ']' : ')';
      return;
    }
  }
}

// column (1-based) of the i-th top-level argument of msg(...) in the line, for error messages
std::size_t arg_column(std::string_view line, std::size_t index) {
  const auto open = line.find('(');
  if (open == std::string_view::npos) return 1;
  int depth = 0;
  std::size_t arg = 0;
  bool in_quote = false;
  for (std::size_t i = open + 1; i < line.size(); ++i) {
    const char c = line[i];
    if (arg == index && !is_blank(c)) return i + 1;
    if (in_quote) {
      if (c == '\\') ++i;
      else if (c == '\'') in_quote = false;
      continue;
    }
    if (c == '\'') in_quote = true;
    else if (c == '(' || c == '[') ++depth;
    else if (c == ')' || c == ']') --depth;
    else if (c == ',' && depth == 0) ++arg;
  }
  return open + 1;
}

bool is_lower_atom(const Term& t) { return t.kind == Term::Kind::atom && !t.text.empty(); }

std::string kind_text(const Term& t) {
  switch (t.kind) {
    case Term::Kind::atom: return "the atom " + clip(t.text);
    case Term::Kind::quoted: return "a quoted atom";
    case Term::Kind::variable: return "the variable " + clip(t.text) + " (an upper-case word)";
    case Term::Kind::integer:
    case Term::Kind::real: return "the number " + clip(t.text);
    case Term::Kind::list: return "a list";
    case Term::Kind::compound: return "the term " + clip(t.text) + "(...)";
  }
  return "a term";
}

}  // namespace

Parsed<Term> parse_term(std::string_view text) { return Parser(text).whole(); }

std::string print(const Term& t) {
  std::string s;
  print_to(t, s);
  return s;
}

Parsed<QakMsg> parse_line(std::string_view line) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  auto parsed = parse_term(line);
  if (auto* e = std::get_if<ParseError>(&parsed)) return *e;
  Term& t = std::get<Term>(parsed);
  if (!t.is("msg", 6)) {
    const std::string what = t.kind == Term::Kind::compound ? clip(t.text) + "(...) with " + std::to_string(t.args.size()) + " arguments" : kind_text(t);
    return ParseError{ParseErrorKind::not_msg, 1,
                      "the line is " + what + "; a message is msg(MSGID,MSGTYPE,SENDER,RECEIVER,CONTENT,SEQNUM), 6 arguments"};
  }
  static const char* names[] = {"MSGID", "MSGTYPE", "SENDER", "RECEIVER", "CONTENT", "SEQNUM"};
  for (std::size_t i : {0u, 2u, 3u}) {
    if (!is_lower_atom(t.args[i]))
      return ParseError{ParseErrorKind::bad_name, arg_column(line, i),
                        std::string(names[i]) + " is " + kind_text(t.args[i]) + "; it must be a lower-case atom (letters, digits, _; first a-z)"};
  }
  QakMsg m;
  const Term& ty = t.args[1];
  const std::string ty_text = ty.kind == Term::Kind::atom ? ty.text : "";
  if (ty_text == "dispatch") m.type = MsgType::dispatch;
  else if (ty_text == "request") m.type = MsgType::request;
  else if (ty_text == "reply") m.type = MsgType::reply;
  else if (ty_text == "event") m.type = MsgType::event;
  else
    return ParseError{ParseErrorKind::bad_type, arg_column(line, 1),
                      "MSGTYPE is " + kind_text(ty) + "; it must be one of dispatch, request, reply, event"};
  if (!t.args[5].is_int())
    return ParseError{ParseErrorKind::bad_seqnum, arg_column(line, 5), "SEQNUM is " + kind_text(t.args[5]) + "; it must be an integer"};
  m.id = t.args[0].text;
  m.sender = t.args[2].text;
  m.receiver = t.args[3].text;
  m.content = std::move(t.args[4]);
  m.seq = t.args[5].integer;
  return m;
}

std::string print(const QakMsg& m) {
  std::string s = "msg(";
  s += m.id;
  s += ',';
  s += type_name(m.type);
  s += ',';
  s += m.sender;
  s += ',';
  s += m.receiver;
  s += ',';
  print_to(m.content, s);
  s += ',';
  s += std::to_string(m.seq);
  s += ')';
  return s;
}

}  // namespace cargotwin::wire
