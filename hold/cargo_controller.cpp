#include "hold/cargo_controller.hpp"

#include <stdexcept>

namespace cargotwin::hold {

robot::GridMap grid_of(const LayoutDef& L) {
  robot::GridMap g;
  g.cols = L.cols;
  g.rows = L.rows;
  g.cell_m = L.cell_m;
  g.free.resize(static_cast<std::size_t>(g.cols * g.rows));
  for (int y = 0; y < g.rows; ++y)
    for (int x = 0; x < g.cols; ++x) g.free[static_cast<std::size_t>(y * g.cols + x)] = L.free({x, y});
  return g;
}

robot::Dir dir_of(Heading h) {
  switch (h) {
    case Heading::up: return robot::Dir::up;
    case Heading::down: return robot::Dir::down;
    case Heading::left: return robot::Dir::left;
    case Heading::right: return robot::Dir::right;
  }
  return robot::Dir::down;
}

void CargoController::configure(const nlohmann::json& c) {
  if (!c.contains("layout")) throw std::invalid_argument("cargo controller: configuration needs a layout");
  layout_ = parse_layout(c.at("layout"), "", "/layout");
  const double hz = c.value("controller_hz", 50.0);
  if (!(hz > 0)) throw std::invalid_argument("cargo controller: controller_hz must be > 0");
  period_s_ = 1.0 / hz;
  std::vector<Product> catalog;
  for (const auto& p : c.value("products", nlohmann::json::array()))
    catalog.push_back({p.at("productId").get<int>(), p.value("name", std::string()), p.at("weight").get<double>()});
  products_ = std::make_unique<ProductService>(catalog);
  CargoConfig cc;
  cc.max_load_kg = c.value("max_load_kg", 500.0);
  cc.product_timeout_s = c.value("product_timeout_s", 5.0);
  cargo_ = std::make_unique<CargoService>(layout_, cc);
  cargorobot_ = std::make_unique<CargoRobot>(layout_);
  robot::BasicRobotConfig bc;
  bc.map = grid_of(layout_);
  bc.start = {layout_.home.x, layout_.home.y};
  bc.start_dir = dir_of(layout_.home_facing);
  basic_ = std::make_unique<robot::BasicRobot>(bc);
  gripper_ = std::make_unique<Gripper>();
  SonarConfig sc;
  sc.dfree_cm = c.value("dfree_cm", 30.0);
  sonar_ = std::make_unique<Sonar>(sc);
  led_ = std::make_unique<Led>();
}

void CargoController::start(sim::Bus& bus) {
  if (!cargo_) throw std::logic_error("cargo controller: start() before configure()");
  bus.attach(products_.get());
  bus.attach(cargo_.get());
  bus.attach(cargorobot_.get());
  bus.attach(basic_.get());
  bus.attach(gripper_.get());
  bus.attach(sonar_.get());
  bus.attach(led_.get());
}

void CargoController::step(const sim::SensorView& v, sim::Commands& out, sim::Bus& bus) {
  if (v.sonar_fresh) sonar_->on_reading(v.t, v.sonar_cm, v.sonar_valid, bus);
  basic_->tick(v, period_s_, out, bus);
  gripper_->tick(v, out, bus);
  cargo_->tick(v.t, bus);
  cargorobot_->tick(v.t, bus);
  bus.deliver();
  out.led_on = led_->on();
}

void register_cargo_controller() {
  sim::register_controller("cargo", [] { return std::make_unique<CargoController>(); });
}

}  // namespace cargotwin::hold
