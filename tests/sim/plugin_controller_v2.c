/* A wheel-level controller of version 2 (sim/controller_c.h), built separately and loaded with
 * `cargotwin run --controller libtest_plugin_controller_v2.so`. It shows what version 2 adds:
 *   - create refuses a configuration without a layout, with its reason (the run says it);
 *   - it is told its actor name and checks it is "basicrobot";
 *   - it declares a period of 0.01 s (100 Hz, twice the scenario's controller rate): the twin must
 *     step it at that period;
 *   - it answers a request at once from on_message (send is allowed there): every moverobot gets
 *     moverobotfailed(n,stepsN) with N = the step calls so far, so a test can see the period;
 *   - it reads the whole sensor view (encoder ticks, range max) and drives forward for 1.5 s, while
 *     the encoder ticks grow, then brakes;
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sim/controller_c.h"

typedef struct {
  long steps;
  long long ticks0;
  int have_ticks0;
  double range_max;
} plugin;

static void* create(const char* config_json, const char* actor_name, char* err, size_t err_len) {
  if (!config_json || !strstr(config_json, "\"layout\"")) {
    snprintf(err, err_len, "test v2 controller: the configuration has no layout");
    return NULL;
  }
  if (!actor_name || strcmp(actor_name, "basicrobot") != 0) {
    snprintf(err, err_len, "test v2 controller: expected to be basicrobot, was told %s", actor_name ? actor_name : "(null)");
    return NULL;
  }
  return calloc(1, sizeof(plugin));
}
static void destroy(void* self) { free(self); }
static double period_s(void* self) {
  (void)self;
  return 0.01;
}
static void on_message(void* self, const ct_message* m, void* engine, ct_send_v2_fn send) {
  plugin* p = self;
  if (m->type == CT_REQUEST && strcmp(m->id, "moverobot") == 0) {
    char payload[64];
    snprintf(payload, sizeof payload, "moverobotfailed(n,steps%ld)", p->steps);
    send(engine, CT_REPLY, "moverobotfailed", m->from, payload);
  }
}
static void step(void* self, const ct_sensor_view_v2* v, ct_commands_v2* out, void* engine, ct_send_v2_fn send) {
  plugin* p = self;
  (void)engine; (void)send;
  ++p->steps;
  if (!p->have_ticks0) {
    p->ticks0 = v->enc_left_ticks;
    p->have_ticks0 = 1;
  }
  p->range_max = v->front_range_max_m;
  const int driving = v->t < 1.5 && v->front_range_max_m > 0;
  out->wheel_left_rad_s = driving ? 0.5 * out->max_wheel_rad_s : 0.0;
  out->wheel_right_rad_s = driving ? 0.5 * out->max_wheel_rad_s : 0.0;
  out->brake = !driving;
  out->gripper = CT_GRIP_NONE;
}

static const ct_controller_api_v2 api = {sizeof(ct_controller_api_v2), CT_CONTROLLER_ABI_V2, create, destroy, period_s, on_message, step};
const ct_controller_api_v2* cargotwin_controller_v2(void) { return &api; }
