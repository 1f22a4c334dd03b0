#pragma once
// productservice: the product registry, as a bus actor named "productservice".
//
// inputs (requests, answered to msg.from):
//   createProduct: product(JSON)    -> createdProduct: productid(PID)     (productid(0) when refused)
//   getProduct: product(PID)        -> getProductAnswer: product(JSON)    (unknown PID: the wrong product)
//   deleteProduct: product(PID)     -> deletedProduct: product(PID)       (product(0) when unknown)
//   getAllProducts: all(X)          -> getAllProductsAnswer: products([JSON,...])   (any payload)
// outputs: only those replies. While outage() is on, no request gets any answer (and none is
//          remembered for later): this is how a scenario makes the registry unreachable.
// JSON   : compact, keys in the order productId, name, weight, e.g. {"productId":17,"name":"p17","weight":170};
//          the weight is the shortest decimal that reads back to the same double ("170", "12.5").
// units  : weight in kg. period: none (purely reactive, no time).
//
// createProduct accepts the JSON bare or in single quotes (the original framework's string form).
// A missing or zero productId is given the next free PID (largest + 1). It is refused (productid(0))
// when the JSON does not parse, the PID is negative, beyond INT_MAX or already taken, when no PID
// is left above the largest, or when the weight is not > 0.
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "sim/bus.hpp"

namespace cargotwin::hold {

// an integer JSON number that an int holds: a productId beyond it (in an answer or a create request)
// is about no product of ours, never cut down to one that is
bool json_fits_int(const nlohmann::json& v);

struct Product {
  int pid = 0;
  std::string name;
  double weight_kg = 0.0;
};

// {"productId":P,"name":N,"weight":W} in the registry's compact form
std::string product_json(const Product& p);
// the wrong product answered for an unknown PID
Product wrong_product();

class ProductService : public sim::Actor {
 public:
  // throws std::invalid_argument when a product has pid <= 0, weight <= 0, or a duplicate pid
  explicit ProductService(const std::vector<Product>& catalog = {});

  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus& bus) override;

  // while on, requests are swallowed without a reply
  void set_outage(bool on) { outage_ = on; }
  bool outage() const { return outage_; }

  // direct access for the scenario runner (no messages, not affected by the outage).
  // create returns the PID stored (p.pid, or the next free one when p.pid == 0), 0 when refused.
  int create(const Product& p);
  bool remove(int pid);
  std::optional<Product> find(int pid) const;
  std::vector<Product> all() const;  // in PID order

 private:
  std::string name_ = "productservice";
  std::map<int, Product> products_;
  bool outage_ = false;
};

}  // namespace cargotwin::hold
