/* The C entry point for a controller compiled separately (a shared library).
 *
 * The library exports one function:
 *     const ct_controller_api* cargotwin_controller_v1(void);
 * returning a table of functions. The engine calls create() once with the controller's JSON config,
 * then step() every period_s() with the sensor view; the controller writes its commands and may send
 * messages through send(). Messages addressed to the controller's actor name (and events) arrive
 * through on_message() before each step. All strings are UTF-8, NUL-terminated, valid only during
 * the call. Units as in sim/controller.hpp. */
#ifndef CARGOTWIN_CONTROLLER_C_H
#define CARGOTWIN_CONTROLLER_C_H
#ifdef __cplusplus
extern "C" {
#endif

typedef struct ct_sensor_view {
  double t;
  double enc_left_rad, enc_right_rad;
  double gyro_z_rad_s;
  int fix_fresh;
  double fix_x_m, fix_y_m, fix_yaw_rad;
  double front_range_m;
  int sonar_fresh, sonar_valid;
  double sonar_cm;
  int gripper_state; /* 0 empty, 1 taking, 2 holding, 3 releasing, 4 failed */
} ct_sensor_view;

typedef struct ct_commands {
  double wheel_left_rad_s, wheel_right_rad_s;
  int brake;
  int gripper; /* 0 none, 1 take, 2 release */
  int led_on;
} ct_commands;

/* type: "request" | "reply" | "dispatch" | "event"; to is ignored for events */
typedef void (*ct_send_fn)(void* engine, const char* type, const char* id, const char* to, const char* payload);

typedef struct ct_controller_api {
  int abi_version; /* 1 */
  void* (*create)(const char* config_json);
  void (*destroy)(void* self);
  double (*period_s)(void* self);
  void (*on_message)(void* self, double t, const char* type, const char* id, const char* from, const char* to,
                     const char* payload);
  void (*step)(void* self, const ct_sensor_view* view, ct_commands* out, void* engine, ct_send_fn send);
} ct_controller_api;

typedef const ct_controller_api* (*ct_entry_fn)(void);

#ifdef __cplusplus
}
#endif
#endif
