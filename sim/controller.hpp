#pragma once
// The plugin boundary. The engine steps each controller at its declared period with a read-only
// view of the sensors, and the controller answers with actuator commands (and bus messages).
// A controller never creates, removes or moves a body: it only sees SensorView and writes Commands.
//
// Built-in controllers register a factory by name (the cargo logic registers "cargo"); a controller
// compiled separately is loaded from a shared library through the C entry point in
// sim/controller_c.h (see load_controller_library).
#include <functional>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sim/bus.hpp"

namespace cargotwin::sim {

enum class GripperState { empty, taking, holding, releasing, failed };
enum class GripperCommand { none, take, release };
const char* to_string(GripperState s);
// why the clamp failed (SensorView::gripper_fault), spelled as the gripper's fail(CAUSE) replies
// and the C view's gripper_detail ("" for none)
enum class GripperFault { none, no_container_in_reach, jammed_taking, jammed_releasing, nothing_to_release };
const char* to_string(GripperFault f);

// What the robot's and the hold's sensors report at one controller tick. Never ground truth:
// encoders are quantised, the localisation fix is noisy and arrives at its own rate, the sonar
// reading is whatever the (possibly faulty) sensor produced.
struct SensorView {
  double t = 0;                      // simulated time, s
  // wheel encoders: accumulated wheel angle relative to the chassis, quantised to the encoder's
  // resolution, rad (left, right); and their raw tick counts
  double enc_left_rad = 0, enc_right_rad = 0;
  long long enc_left_ticks = 0, enc_right_ticks = 0;
  double gyro_z_rad_s = 0;           // yaw rate about the hold's z, noisy, rad/s
  // the localisation sensor (an indoor positioning fix): valid only on ticks where a new fix came
  bool fix_fresh = false;
  double fix_x_m = 0, fix_y_m = 0, fix_yaw_rad = 0;  // hold frame
  double front_range_m = 0;          // forward obstacle range finder, m (max range when nothing)
  double front_range_max_m = 0;
  // the IOPort sonar: a new reading only on its own ticks (sonar_hz)
  bool sonar_fresh = false;
  bool sonar_valid = true;           // false: the sensor sent nothing this period (silent)
  double sonar_cm = 0;
  GripperState gripper = GripperState::empty;
  GripperFault gripper_fault = GripperFault::none;  // the cause when failed
};

struct Commands {
  double wheel_left_rad_s = 0, wheel_right_rad_s = 0;  // wheel-speed set points for the motor drives
  bool brake = false;                                  // hold both wheels still with full torque
  GripperCommand gripper = GripperCommand::none;       // edge-triggered: acted on once
  bool gripper_hold = false;                           // level: a stroke in progress stops where it is
  bool led_on = false;
};

class Controller {
 public:
  virtual ~Controller() = default;
  virtual void configure(const nlohmann::json& config) = 0;  // throws std::invalid_argument on bad config
  virtual double period_s() const = 0;                        // how often step() runs
  // once, before the first step: attach the controller's actors to the bus
  virtual void start(Bus& bus) = 0;
  // one tick: read sensors (and the bus, on which the controller's actors are attached), write commands
  virtual void step(const SensorView& view, Commands& out, Bus& bus) = 0;
};

using ControllerFactory = std::function<std::unique_ptr<Controller>()>;

// registry of built-in controllers
void register_controller(const std::string& name, ControllerFactory f);
std::unique_ptr<Controller> make_controller(const std::string& name);  // nullptr if unknown
std::vector<std::string> controller_names();

// a command that breaks the boundary's rules (a NaN or too fast wheel speed, an unknown gripper
// command): thrown by a library controller's step(), before the command reaches the physics
struct CommandError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// a controller from a shared library exporting the C entry point of sim/controller_c.h (version 2,
// or version 1); it is attached to the bus as actor_name. max_wheel_rad_s: the wheel set points'
// limit. Throws std::runtime_error naming the file and what is missing.
std::unique_ptr<Controller> load_controller_library(const std::string& path, const std::string& actor_name,
                                                    double max_wheel_rad_s = 12.0);

}  // namespace cargotwin::sim
