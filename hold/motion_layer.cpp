#include "hold/motion_layer.hpp"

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

void MotionLayer::configure(const nlohmann::json& c) {
  if (!c.contains("layout")) throw std::invalid_argument("motion layer: configuration needs a layout");
  layout_ = parse_layout(c.at("layout"), "", "/layout");
  const double hz = c.value("controller_hz", 50.0);
  if (!(hz > 0)) throw std::invalid_argument("motion layer: controller_hz must be > 0");
  period_s_ = 1.0 / hz;
  robot::BasicRobotConfig bc;
  bc.map = grid_of(layout_);
  bc.start = layout_.home;
  bc.start_dir = layout_.home_facing;
  basic_ = std::make_unique<robot::BasicRobot>(bc);
  gripper_ = std::make_unique<Gripper>();
}

void MotionLayer::start(sim::Bus& bus) {
  if (!basic_) throw std::logic_error("motion layer: start() before configure()");
  bus.attach(basic_.get());
  bus.attach(gripper_.get());
}

void MotionLayer::step(const sim::SensorView& v, sim::Commands& out, sim::Bus& bus) {
  basic_->tick(v, period_s_, out, bus);
  gripper_->tick(v, out, bus);
}

}  // namespace cargotwin::hold
