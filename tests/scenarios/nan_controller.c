/* A broken controller, loaded with `cargotwin run --controller libtest_nan_controller.so`: after
 * 1 s of simulated time it commands NaN wheel speeds, as a buggy team controller might (a division
 * by zero in its own code). The twin must end the run as failed with the reason, not hang or crash. */
#include <math.h>
#include <stdlib.h>

#include "sim/controller_c.h"

static void* create(const char* config_json) {
  (void)config_json;
  return malloc(1);
}
static void destroy(void* self) { free(self); }
static double period_s(void* self) {
  (void)self;
  return 0.02;
}
static void on_message(void* self, double t, const char* type, const char* id, const char* from, const char* to,
                       const char* payload) {
  (void)self; (void)t; (void)type; (void)id; (void)from; (void)to; (void)payload;
}
static void step(void* self, const ct_sensor_view* v, ct_commands* out, void* engine, ct_send_fn send) {
  (void)self; (void)engine; (void)send;
  out->wheel_left_rad_s = v->t < 1.0 ? 2.0 : NAN;
  out->wheel_right_rad_s = v->t < 1.0 ? 2.0 : NAN;
  out->brake = 0;
}

static const ct_controller_api api = {1, create, destroy, period_s, on_message, step};
const ct_controller_api* cargotwin_controller_v1(void) { return &api; }
