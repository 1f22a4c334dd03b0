#include "hold/productservice.hpp"

#include <charconv>
#include <climits>
#include <stdexcept>
#include <string_view>

#include <nlohmann/json.hpp>

#include "sim/term.hpp"

namespace cargotwin::hold {

namespace {

// shortest decimal text that reads back to the same double; integers print without ".0"
std::string shortest(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

// the text inside the outermost parentheses of "functor(...)": JSON holds commas and braces that
// the term splitter would cut, so it is taken whole. Single quotes around it are dropped.
std::string inner_text(std::string_view payload) {
  const auto open = payload.find('(');
  const auto close = payload.rfind(')');
  if (open == std::string_view::npos || close == std::string_view::npos || close <= open) return "";
  std::string_view s = payload.substr(open + 1, close - open - 1);
  while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
  while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
  if (s.size() >= 2 && s.front() == '\'' && s.back() == '\'') s = s.substr(1, s.size() - 2);
  return std::string(s);
}

std::optional<int> parse_pid(const std::string& text) {
  int v = 0;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), v);
  if (r.ec != std::errc() || r.ptr != text.data() + text.size()) return std::nullopt;
  return v;
}

}  // namespace

std::string product_json(const Product& p) {
  // built by hand: nlohmann sorts keys and prints 170.0, the registry prints 170
  std::string s = "{\"productId\":";
  s += std::to_string(p.pid);
  s += ",\"name\":";
  s += nlohmann::json(p.name).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  s += ",\"weight\":";
  s += shortest(p.weight_kg);
  s += '}';
  return s;
}

Product wrong_product() { return Product{0, "wrong", 0.0}; }

bool json_fits_int(const nlohmann::json& v) {
  if (v.is_number_unsigned()) return v.get<std::uint64_t>() <= static_cast<std::uint64_t>(INT_MAX);
  return v.is_number_integer() && v.get<std::int64_t>() >= INT_MIN && v.get<std::int64_t>() <= INT_MAX;
}

ProductService::ProductService(const std::vector<Product>& catalog) {
  for (const auto& p : catalog) {
    if (p.pid <= 0)
      throw std::invalid_argument("productservice: product '" + p.name + "' has productId " +
                                  std::to_string(p.pid) + "; give it an integer > 0");
    if (!(p.weight_kg > 0.0))
      throw std::invalid_argument("productservice: product " + std::to_string(p.pid) +
                                  " has weight " + shortest(p.weight_kg) + "; give it a weight in kg > 0");
    if (!products_.emplace(p.pid, p).second)
      throw std::invalid_argument("productservice: productId " + std::to_string(p.pid) +
                                  " appears twice; make each productId unique");
  }
}

int ProductService::create(const Product& p) {
  Product q = p;
  if (q.pid < 0 || !(q.weight_kg > 0.0)) return 0;
  if (q.pid == 0) {
    // the next free PID: largest + 1, none left above INT_MAX
    if (!products_.empty() && products_.rbegin()->first == INT_MAX) return 0;
    q.pid = products_.empty() ? 1 : products_.rbegin()->first + 1;
  }
  if (!products_.emplace(q.pid, q).second) return 0;
  return q.pid;
}

bool ProductService::remove(int pid) { return products_.erase(pid) > 0; }

std::optional<Product> ProductService::find(int pid) const {
  const auto it = products_.find(pid);
  if (it == products_.end()) return std::nullopt;
  return it->second;
}

std::vector<Product> ProductService::all() const {
  std::vector<Product> v;
  v.reserve(products_.size());
  for (const auto& [pid, p] : products_) v.push_back(p);
  return v;
}

void ProductService::on_message(const sim::Message& m, sim::Bus& bus) {
  if (m.type != sim::MsgType::request) return;
  // an unreachable registry: the request is lost, the caller's timeout must notice
  if (outage_) return;

  if (m.id == "createProduct") {
    int pid = 0;
    const auto j = nlohmann::json::parse(inner_text(m.payload), nullptr, false);
    if (j.is_object() && j.contains("weight") && j["weight"].is_number()) {
      Product p;
      // a productId outside int is refused, never cut down to another PID (-1: refused by create)
      p.pid = 0;
      if (j.contains("productId") && j["productId"].is_number_integer()) p.pid = json_fits_int(j["productId"]) ? j["productId"].get<int>() : -1;
      p.name = j.contains("name") && j["name"].is_string() ? j["name"].get<std::string>() : "";
      p.weight_kg = j["weight"].get<double>();
      pid = create(p);
    }
    bus.reply("createdProduct", name_, m.from, sim::make_term("productid", {std::to_string(pid)}));
  } else if (m.id == "getProduct") {
    const auto pid = parse_pid(sim::first_arg(m.payload));
    const auto p = pid ? find(*pid) : std::nullopt;
    bus.reply("getProductAnswer", name_, m.from, sim::make_term("product", {product_json(p ? *p : wrong_product())}));
  } else if (m.id == "deleteProduct") {
    const auto pid = parse_pid(sim::first_arg(m.payload));
    const bool removed = pid && remove(*pid);
    bus.reply("deletedProduct", name_, m.from, sim::make_term("product", {std::to_string(removed ? *pid : 0)}));
  } else if (m.id == "getAllProducts") {
    std::string list = "[";
    for (const auto& [pid, p] : products_) {
      if (list.size() > 1) list += ',';
      list += product_json(p);
    }
    list += ']';
    bus.reply("getAllProductsAnswer", name_, m.from, sim::make_term("products", {list}));
  }
}

}  // namespace cargotwin::hold
