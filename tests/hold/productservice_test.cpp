#include "hold/productservice.hpp"

#include <catch2/catch.hpp>

#include "cargo_fixtures.hpp"

using namespace cargotwin;
using namespace cargotwin::hold;
using hold::testing::Recorder;

namespace {

struct Rig {
  sim::Bus bus;
  ProductService ps{{{17, "p17", 170.0}, {3, "light", 12.5}, {40, "tenth", 0.1}}};
  Recorder client{"client"};
  Rig() {
    bus.attach(&ps);
    bus.attach(&client);
  }
  // send one request and return the single answer as "id: payload" ("" if none came)
  std::string ask(const std::string& id, const std::string& payload) {
    const auto before = client.got.size();
    bus.request(id, "client", "productservice", payload);
    bus.deliver();
    if (client.got.size() == before) return "";
    REQUIRE(client.got.size() == before + 1);
    const auto& m = client.got.back();
    CHECK(m.type == sim::MsgType::reply);
    CHECK(m.from == "productservice");
    return m.id + ": " + m.payload;
  }
};

}  // namespace

TEST_CASE("getProduct answers the compact JSON, keys in order, shortest weights", "[productservice]") {
  Rig r;
  CHECK(r.ask("getProduct", "product(17)") == R"(getProductAnswer: product({"productId":17,"name":"p17","weight":170}))");
  CHECK(r.ask("getProduct", "product(3)") == R"(getProductAnswer: product({"productId":3,"name":"light","weight":12.5}))");
  CHECK(r.ask("getProduct", "product(40)") == R"(getProductAnswer: product({"productId":40,"name":"tenth","weight":0.1}))");
}

TEST_CASE("an unknown or malformed PID gets the wrong product", "[productservice]") {
  Rig r;
  const std::string wrong = R"(getProductAnswer: product({"productId":0,"name":"wrong","weight":0}))";
  CHECK(r.ask("getProduct", "product(99)") == wrong);
  CHECK(r.ask("getProduct", "product(abc)") == wrong);
  CHECK(r.ask("getProduct", "product()") == wrong);
}

TEST_CASE("createProduct stores a product and answers its PID", "[productservice]") {
  Rig r;
  CHECK(r.ask("createProduct", R"(product({"productId":21,"name":"x","weight":3.5}))") == "createdProduct: productid(21)");
  CHECK(r.ask("getProduct", "product(21)") == R"(getProductAnswer: product({"productId":21,"name":"x","weight":3.5}))");
  // the original framework's quoted string form
  CHECK(r.ask("createProduct", R"(product('{"productId":22,"name":"q","weight":1}'))") == "createdProduct: productid(22)");
  // no productId: the next free one (largest + 1)
  CHECK(r.ask("createProduct", R"(product({"name":"auto","weight":2}))") == "createdProduct: productid(41)");
  REQUIRE(r.ps.find(41));
  CHECK(r.ps.find(41)->name == "auto");
}

TEST_CASE("createProduct refuses bad products with productid(0)", "[productservice]") {
  Rig r;
  CHECK(r.ask("createProduct", R"(product({"productId":17,"name":"dup","weight":1}))") == "createdProduct: productid(0)");
  CHECK(r.ps.find(17)->name == "p17");  // the original is untouched
  CHECK(r.ask("createProduct", R"(product({"productId":5,"name":"zero","weight":0}))") == "createdProduct: productid(0)");
  CHECK(r.ask("createProduct", R"(product({"productId":-2,"name":"neg","weight":1}))") == "createdProduct: productid(0)");
  CHECK(r.ask("createProduct", "product(not json)") == "createdProduct: productid(0)");
  CHECK(r.ps.all().size() == 3);
}

TEST_CASE("deleteProduct removes and answers the PID; unknown answers product(0)", "[productservice]") {
  Rig r;
  CHECK(r.ask("deleteProduct", "product(17)") == "deletedProduct: product(17)");
  CHECK_FALSE(r.ps.find(17));
  CHECK(r.ask("getProduct", "product(17)") == R"(getProductAnswer: product({"productId":0,"name":"wrong","weight":0}))");
  CHECK(r.ask("deleteProduct", "product(17)") == "deletedProduct: product(0)");
}

TEST_CASE("getAllProducts answers the list in PID order", "[productservice]") {
  Rig r;
  CHECK(r.ask("getAllProducts", "all(x)") ==
        R"(getAllProductsAnswer: products([{"productId":3,"name":"light","weight":12.5},)"
        R"({"productId":17,"name":"p17","weight":170},{"productId":40,"name":"tenth","weight":0.1}]))");
  ProductService empty;
  sim::Bus bus;
  Recorder c("client");
  bus.attach(&empty);
  bus.attach(&c);
  bus.request("getAllProducts", "client", "productservice", "all(x)");
  bus.deliver();
  REQUIRE(c.got.size() == 1);
  CHECK(c.got[0].payload == "products([])");
}

TEST_CASE("while in outage no request is answered, and none later", "[productservice]") {
  Rig r;
  r.ps.set_outage(true);
  CHECK(r.ask("getProduct", "product(17)").empty());
  CHECK(r.ask("createProduct", R"(product({"productId":30,"name":"x","weight":1}))").empty());
  CHECK_FALSE(r.ps.find(30));  // a swallowed request does nothing
  r.ps.set_outage(false);
  CHECK(r.client.got.empty());  // nothing was kept to be answered later
  CHECK(r.ask("getProduct", "product(17)") == R"(getProductAnswer: product({"productId":17,"name":"p17","weight":170}))");
}

TEST_CASE("names are escaped as JSON strings", "[productservice]") {
  CHECK(product_json({5, "a \"b\"", 2.25}) == R"({"productId":5,"name":"a \"b\"","weight":2.25})");
}

TEST_CASE("direct accessors and a catalog with mistakes", "[productservice]") {
  ProductService ps({{1, "a", 1.0}});
  CHECK(ps.create({0, "b", 2.0}) == 2);
  CHECK(ps.create({2, "c", 2.0}) == 0);
  CHECK(ps.remove(1));
  CHECK_FALSE(ps.remove(1));
  CHECK(ps.all().size() == 1);
  CHECK_THROWS_AS(ProductService({{1, "a", 1.0}, {1, "b", 2.0}}), std::invalid_argument);
  CHECK_THROWS_AS(ProductService({{0, "a", 1.0}}), std::invalid_argument);
  CHECK_THROWS_AS(ProductService({{4, "a", 0.0}}), std::invalid_argument);
}

TEST_CASE("createProduct: PIDs an int cannot hold are refused, never cut down to another PID", "[productservice][hostile]") {
  Rig r;
  // 4294967313 = 2^32 + 17: cut to an int it would be 17
  CHECK(r.ask("createProduct", R"(product({"productId":4294967313,"name":"big","weight":1}))") == "createdProduct: productid(0)");
  CHECK(r.ask("createProduct", R"(product({"productId":18446744073709551615,"name":"u","weight":1}))") == "createdProduct: productid(0)");
  CHECK(r.ps.find(17)->name == "p17");
  CHECK(r.ps.all().size() == 3);
  // the largest PID is INT_MAX: there is no next one to give
  CHECK(r.ask("createProduct", R"(product({"productId":2147483647,"name":"last","weight":1}))") ==
        "createdProduct: productid(2147483647)");
  CHECK(r.ask("createProduct", R"(product({"name":"next","weight":1}))") == "createdProduct: productid(0)");
  CHECK(r.ps.all().size() == 4);
}
