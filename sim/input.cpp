#include "sim/input.hpp"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

namespace cargotwin::sim {

using nlohmann::json;

namespace {

constexpr std::uintmax_t k_max_file_bytes = 64u << 20;  // 64 MiB: a scenario, a layout or a products file
constexpr int k_max_depth = 64;                          // levels of arrays and objects in a JSON document

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// optimal-string-alignment distance: insertions, deletions, substitutions, adjacent swaps
std::size_t edit_distance(const std::string& a, const std::string& b) {
  const std::size_t n = a.size(), m = b.size();
  std::vector<std::vector<std::size_t>> d(n + 1, std::vector<std::size_t>(m + 1, 0));
  for (std::size_t i = 0; i <= n; ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= m; ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= n; ++i) {
    for (std::size_t j = 1; j <= m; ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  }
  return d[n][m];
}


}  // namespace

std::string did_you_mean(const std::string& word, const std::vector<std::string>& allowed) {
  // no name is this long: no hint (and no edit-distance table of a megabyte key)
  if (word.size() > 64) return "";
  const std::string w = lower(word);
  std::string best;
  std::size_t best_d = std::string::npos;
  for (const auto& a : allowed) {
    const std::string al = lower(a);
    std::size_t d = edit_distance(w, al);
    // a prefix of at least three letters ("max_load" for "max_load_kg") counts as close
    const bool prefix = w.size() >= 3 && al.size() >= 3 &&
                        (al.rfind(w, 0) == 0 || w.rfind(al, 0) == 0);
    if (prefix) d = std::min<std::size_t>(d, 1);
    if (d < best_d) {
      best_d = d;
      best = a;
    }
  }
  // short words tolerate one edit, longer ones a third of their length (at least two)
  const std::size_t limit = w.size() <= 4 ? 1 : std::max<std::size_t>(2, w.size() / 3);
  return best_d <= limit ? best : std::string();
}

std::string join(const std::vector<std::string>& v, const std::string& sep) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i) s += sep;
    s += v[i];
  }
  return s;
}

std::string num_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.12g", v);
  return buf;
}

std::string cell_text(GridCell c) { return "[" + std::to_string(c.x) + ", " + std::to_string(c.y) + "]"; }

bool integral(const json& v) {
  if (v.is_number_integer()) return true;
  if (!v.is_number_float()) return false;
  const double d = v.get<double>();
  return std::isfinite(d) && std::nearbyint(d) == d;
}

std::string one_of_message(const std::string& got, const std::vector<std::string>& allowed) {
  std::string msg;
  const std::string hint = did_you_mean(got, allowed);
  if (!hint.empty()) msg += " (did you mean \"" + hint + "\"?)";
  return msg + "; allowed: " + join(allowed);
}

std::string pointer_token(const std::string& key) {
  std::string s;
  for (char c : key) {
    if (c == '~') s += "~0";
    else if (c == '/') s += "~1";
    else s += c;
  }
  return s;
}

void reject_unknown_keys(const json& obj, const std::vector<std::string>& allowed, const std::string& file,
                         const std::string& pointer, const std::string& context) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    if (std::find(allowed.begin(), allowed.end(), it.key()) != allowed.end()) continue;
    const std::string shown = it.key().size() > 60 ? it.key().substr(0, 57) + "..." : it.key();
    std::string msg = "unknown key \"" + shown + "\"" + context;
    const std::string hint = did_you_mean(it.key(), allowed);
    if (!hint.empty()) msg += " (did you mean \"" + hint + "\"?)";
    msg += "; allowed: " + join(allowed);
    throw InputError(file, pointer + "/" + pointer_token(it.key()), msg);
  }
}

std::string describe_json(const json& v) {
  std::string s = v.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

std::string read_text_file(const std::string& path, const std::string& referer, const std::string& pointer) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    throw InputError(referer, pointer, "file not found: " + path);
  if (std::filesystem::is_directory(path, ec))
    throw InputError(referer, pointer, "is a directory, not a file: " + path);
  // a device or a pipe (/dev/zero, /dev/stdin) could be read forever
  if (!std::filesystem::is_regular_file(path, ec))
    throw InputError(referer, pointer, "is not a regular file: " + path + "; allowed: a JSON file");
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw InputError(referer, pointer, "cannot read file: " + path);
  if (size > k_max_file_bytes)
    throw InputError(referer, pointer, "file too large: " + path + " has " + std::to_string(size) +
                                           " bytes; allowed: at most " + std::to_string(k_max_file_bytes));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(referer, pointer, "cannot read file: " + path);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

namespace {

// One SAX pass over a JSON text, building nothing: where a syntax error is (its byte), the first key
// repeated inside one object (JSON would keep the last silently, and a repeated "at" or "count"
// must not pass unnoticed), and nesting deeper than k_max_depth (every recursive walk over such a
// document, printing, copying, comparing, would exhaust the stack). Linear in the text, unlike
// nlohmann's callback parser, which rescans an array for discarded values after each element.
class StructureCheck final : public json::json_sax_t {
 public:
  std::string duplicate_pointer, duplicate_key, deep_pointer;
  bool failed = false;
  std::size_t error_byte = 0;
  std::string error_what, error_token;

  bool null() override { return element(); }
  bool boolean(bool) override { return element(); }
  bool number_integer(json::number_integer_t) override { return element(); }
  bool number_unsigned(json::number_unsigned_t) override { return element(); }
  bool number_float(json::number_float_t, const json::string_t&) override { return element(); }
  bool string(json::string_t&) override { return element(); }
  bool binary(json::binary_t&) override { return element(); }
  bool start_object(std::size_t) override { return open(false); }
  bool start_array(std::size_t) override { return open(true); }
  bool end_object() override { return close(); }
  bool end_array() override { return close(); }
  bool key(json::string_t& k) override {
    auto& top = stack_.back();
    if (!top.keys.insert(k).second && duplicate_pointer.empty()) {
      duplicate_pointer = pointer(stack_.size() - 1) + "/" + pointer_token(k);
      duplicate_key = k;
    }
    top.key = k;
    return true;
  }
  bool parse_error(std::size_t byte, const std::string& token, const nlohmann::detail::exception& e) override {
    failed = true;
    error_byte = byte;
    error_token = token;
    error_what = e.what();
    return false;
  }

 private:
  struct Frame {
    bool array = false;
    long index = -1;  // current element, arrays
    std::string key;  // current member, objects
    std::set<std::string> keys;
  };
  std::vector<Frame> stack_;

  // the pointer of the value the first n frames lead to
  std::string pointer(std::size_t n) const {
    std::string p;
    for (std::size_t i = 0; i < n; ++i)
      p += "/" + (stack_[i].array ? std::to_string(stack_[i].index) : pointer_token(stack_[i].key));
    return p;
  }
  bool element() {
    if (!stack_.empty() && stack_.back().array) ++stack_.back().index;
    return true;
  }
  bool open(bool array) {
    element();
    if (stack_.size() >= static_cast<std::size_t>(k_max_depth)) {
      deep_pointer = pointer(stack_.size());
      return false;
    }
    stack_.push_back(Frame{array, -1, {}, {}});
    return true;
  }
  bool close() {
    if (!stack_.empty()) stack_.pop_back();
    return true;
  }
};

}  // namespace

json parse_json_text(const std::string& text, const std::string& file) {
  StructureCheck check;
  json::sax_parse(text, &check);
  if (check.failed) {
    // line and column of the byte where the parser gave up
    std::size_t line = 1, col = 1;
    const std::size_t upto = std::min<std::size_t>(check.error_byte > 0 ? check.error_byte - 1 : 0, text.size());
    for (std::size_t i = 0; i < upto; ++i) {
      if (text[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    std::string why = check.error_what;
    // "syntax error ...", or "number overflow parsing '1e999'" (a number no double holds)
    const auto p = std::min(why.find("syntax error"), why.find("number overflow"));
    why = p == std::string::npos ? why : why.substr(p);
    if (why.rfind("number overflow", 0) == 0) {
      // the parser stops at the number's last character: name its first
      col -= std::min(col - 1, check.error_token.empty() ? 0 : check.error_token.size() - 1);
      why += "; allowed: numbers a double holds (|x| < 1.8e308)";
    }
    throw InputError(file, "", "invalid JSON at line " + std::to_string(line) + ", column " + std::to_string(col) + ": " + why);
  }
  if (!check.deep_pointer.empty())
    throw InputError(file, check.deep_pointer,
                     "nested more than " + std::to_string(k_max_depth) + " levels deep; allowed: at most " +
                         std::to_string(k_max_depth) + " levels of arrays and objects");
  if (!check.duplicate_pointer.empty())
    throw InputError(file, check.duplicate_pointer,
                     "key \"" + check.duplicate_key + "\" appears twice in the same object; allowed: each key once");
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    // the check above read the same text: not expected, but never an internal error
    throw InputError(file, "", std::string("invalid JSON: ") + e.what());
  }
}


// ---------------------------------------------------------------------------------------------
// the value checker

void InputChecker::fail(const std::string& ptr, const std::string& what) const { throw InputError(file, prefix + ptr, what); }

const json& InputChecker::need(const json& obj, const std::string& key, const std::string& ptr, const std::string& what) const {
  if (!obj.contains(key))
    fail(ptr, "missing required key \"" + key + "\"" + (what.empty() ? std::string() : " (" + what + ")"));
  return obj.at(key);
}

void InputChecker::keys(const json& obj, const std::vector<std::string>& allowed, const std::string& ptr,
                        const std::string& context) const {
  reject_unknown_keys(obj, allowed, file, prefix + ptr, context);
}

void InputChecker::object(const json& v, const std::string& ptr, const std::string& what) const {
  if (!v.is_object()) fail(ptr, "must be " + what + ", got " + describe_json(v));
}

std::string InputChecker::string(const json& v, const std::string& ptr, bool non_empty) const {
  if (!v.is_string() || (non_empty && v.get<std::string>().empty()))
    fail(ptr, std::string("must be a ") + (non_empty ? "non-empty " : "") + "string, got " + describe_json(v));
  return v.get<std::string>();
}

bool InputChecker::boolean(const json& v, const std::string& ptr) const {
  if (!v.is_boolean()) fail(ptr, "must be true or false, got " + describe_json(v));
  return v.get<bool>();
}

double InputChecker::number(const json& v, const std::string& ptr, double min, bool min_exclusive, double max) const {
  std::string range = (min_exclusive ? "> " : ">= ") + num_text(min);
  if (std::isfinite(max)) range += " and <= " + num_text(max);
  if (!v.is_number() || !std::isfinite(v.get<double>())) fail(ptr, "must be a number " + range + ", got " + describe_json(v));
  const double d = v.get<double>();
  if (min_exclusive ? !(d > min) : !(d >= min)) fail(ptr, "must be a number " + range + ", got " + describe_json(v));
  if (d > max) fail(ptr, "must be a number " + range + ", got " + describe_json(v));
  return d;
}

long long InputChecker::integer(const json& v, const std::string& ptr, long long min, long long max) const {
  std::string range = ">= " + std::to_string(min);
  if (max != LLONG_MAX) range += " and <= " + std::to_string(max);
  if (!integral(v)) fail(ptr, "must be an integer " + range + ", got " + describe_json(v));
  long long n = 0;
  if (v.is_number_unsigned()) {
    const std::uint64_t u = v.get<std::uint64_t>();
    n = u > static_cast<std::uint64_t>(LLONG_MAX) ? LLONG_MAX : static_cast<long long>(u);
  } else if (v.is_number_integer()) {
    n = v.get<long long>();
  } else {
    const double d = v.get<double>();
    if (std::fabs(d) > 9.0e15) fail(ptr, "must be an integer " + range + ", got " + describe_json(v));
    n = static_cast<long long>(d);
  }
  if (n < min || n > max) fail(ptr, "must be an integer " + range + ", got " + describe_json(v));
  return n;
}

std::string InputChecker::choice(const json& v, const std::string& ptr, const std::vector<std::string>& allowed) const {
  if (!v.is_string()) fail(ptr, "must be a string, got " + describe_json(v) + "; allowed: " + join(allowed));
  const std::string s = v.get<std::string>();
  if (std::find(allowed.begin(), allowed.end(), s) == allowed.end())
    fail(ptr, "\"" + s + "\" is not allowed" + one_of_message(s, allowed));
  return s;
}

GridCell InputChecker::cell(const json& v, const std::string& ptr) const {
  // beyond 1e6 the value cannot be a cell of any grid (and would not fit an int)
  if (!v.is_array() || v.size() != 2 || !integral(v[0]) || !integral(v[1]) || std::fabs(v[0].get<double>()) > 1e6 ||
      std::fabs(v[1].get<double>()) > 1e6)
    fail(ptr, "must be a cell [x, y] of two integers (column, row), got " + describe_json(v));
  return GridCell{static_cast<int>(v[0].get<double>()), static_cast<int>(v[1].get<double>())};
}

Dir InputChecker::heading(const json& v, const std::string& ptr) const {
  if (v.is_string())
    if (auto h = dir_from_string(v.get<std::string>())) return *h;
  fail(ptr, "must be a heading, got " + describe_json(v) + "; allowed: up, down, left, right");
}

}  // namespace cargotwin::sim
