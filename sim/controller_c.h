/* cargotwin's wheel-level plug-in: a robot controller compiled separately (a shared library) that
 * replaces the twin's motion layer (the basicrobot and the gripper actor): sensors in, wheel and
 * clamp commands out, and messages on the bus under the actor name the twin gives it ("basicrobot":
 * the system under test sends it basicrobot24's requests, see docs/MESSAGES.md).
 * Plain C; with sim/ct_message.h (which it includes) it is all a team needs. docs/PLUGINS.md has a
 * walk-through.
 *
 * Version 2 (use this one). The library exports
 *     const ct_controller_api_v2* cargotwin_controller_v2(void);
 * The twin:
 *   1. create(config_json, actor_name, err, err_len): once. config_json is
 *        {"layout": {...the scenario format's layout object...}, "controller_hz": 50}
 *      NULL refuses it; the library writes why into err (NUL-terminated, at most err_len bytes).
 *   2. period_s(self): read once after create; the twin steps the controller every period_s of
 *      simulated time, rounded to a whole number of physics steps (at least one). Allowed (0, 10] s.
 *   3. on_message(self, msg, engine, send): every message addressed to actor_name, and every event
 *      sent by another actor, as it is delivered; the library may answer at once with send().
 *   4. step(self, view, out, engine, send): every period; `out` holds the last commands, the
 *      library overwrites what it wants to change. send() may be called here too.
 *   5. destroy(self) at the end of the run.
 * send(engine, type, id, to, payload): a message from actor_name (`to` is ignored for events).
 * The commands are checked when step() returns, before they reach the physics: a wheel speed that
 * is not a finite number within +-max_wheel_rad_s (the motors' no-load speed), an unknown gripper
 * command or a brake that is not 0/1 ends the run as failed with a message naming the field, the
 * value and the limit.
 * Structs carry their size (sizeof as the twin was built): fields are only appended, so a library
 * built against an older header still reads its fields at the same offsets.
 *
 * Version 1 (cargotwin_controller_v1, the table ct_controller_api below) is still loaded: no actor
 * name, no error text, no send from on_message, the short sensor view; prefer version 2. */
#ifndef CARGOTWIN_CONTROLLER_C_H
#define CARGOTWIN_CONTROLLER_C_H
#include <stddef.h>

#include "sim/ct_message.h"
#ifdef __cplusplus
extern "C" {
#endif

typedef enum ct_gripper_state {
  CT_GRIPPER_EMPTY = 0,
  CT_GRIPPER_TAKING = 1,
  CT_GRIPPER_HOLDING = 2,
  CT_GRIPPER_RELEASING = 3,
  CT_GRIPPER_FAILED = 4
} ct_gripper_state;

typedef enum ct_gripper_command { CT_GRIP_NONE = 0, CT_GRIP_TAKE = 1, CT_GRIP_RELEASE = 2 } ct_gripper_command;

/* ---- version 2 ---- */
#define CT_CONTROLLER_ABI_V2 2

/* what the robot's and the hold's sensors report at one step; never ground truth (units SI, hold
 * frame: x right, y down, yaw from +x towards +y) */
typedef struct ct_sensor_view_v2 {
  size_t size;                         /* sizeof(ct_sensor_view_v2) of the twin */
  double t;                            /* simulated time, s */
  double enc_left_rad, enc_right_rad;  /* wheel angle relative to the chassis, quantised, rad */
  long long enc_left_ticks, enc_right_ticks; /* the same as raw encoder ticks */
  double gyro_z_rad_s;                 /* yaw rate, noisy */
  int fix_fresh;                       /* 1 when a new localisation fix came this step */
  double fix_x_m, fix_y_m, fix_yaw_rad;
  double front_range_m;                /* forward range finder; front_range_max_m when nothing is in range */
  double front_range_max_m;
  int sonar_fresh, sonar_valid;        /* the IOPort sonar: a new reading this step; 0 valid = silent sensor */
  double sonar_cm;
  ct_gripper_state gripper;
  const char* gripper_detail;          /* the failure cause when failed, else "" */
} ct_sensor_view_v2;

typedef struct ct_commands_v2 {
  size_t size;                         /* sizeof(ct_commands_v2) of the twin */
  double wheel_left_rad_s, wheel_right_rad_s; /* wheel-speed set points for the motor drives */
  int brake;                           /* 1: hold both wheels still with the holding brakes */
  ct_gripper_command gripper;          /* edge-triggered: acted on once */
  int gripper_hold;                    /* 1: a clamp stroke in progress stops where it is */
  double max_wheel_rad_s;              /* read-only: the limit of the two wheel set points */
} ct_commands_v2;

typedef void (*ct_send_v2_fn)(void* engine, ct_msg_type type, const char* id, const char* to, const char* payload);

typedef struct ct_controller_api_v2 {
  size_t size;                         /* sizeof(ct_controller_api_v2) of the library */
  int abi_version;                     /* CT_CONTROLLER_ABI_V2 */
  void* (*create)(const char* config_json, const char* actor_name, char* err, size_t err_len);
  void (*destroy)(void* self);
  double (*period_s)(void* self);
  void (*on_message)(void* self, const ct_message* msg, void* engine, ct_send_v2_fn send);
  void (*step)(void* self, const ct_sensor_view_v2* view, ct_commands_v2* out, void* engine, ct_send_v2_fn send);
} ct_controller_api_v2;

typedef const ct_controller_api_v2* (*ct_entry_v2_fn)(void);

/* ---- version 1 (kept loading) ---- */
typedef struct ct_sensor_view {
  double t;
  double enc_left_rad, enc_right_rad;
  double gyro_z_rad_s;
  int fix_fresh;
  double fix_x_m, fix_y_m, fix_yaw_rad;
  double front_range_m;
  int sonar_fresh, sonar_valid;
  double sonar_cm;
  int gripper_state; /* a ct_gripper_state */
} ct_sensor_view;

typedef struct ct_commands {
  double wheel_left_rad_s, wheel_right_rad_s;
  int brake;
  int gripper; /* a ct_gripper_command */
  int led_on;  /* ignored: the LED is the environment's device, switched by led dispatches */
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
