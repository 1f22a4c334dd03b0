/* A minimal wheel-level controller of the older version 1 (sim/controller_c.h), built separately:
 * loaded with `cargotwin run --controller libtest_plugin_controller.so`, it replaces the motion
 * layer as the actor "basicrobot". It answers every request it gets with
 * moverobotfailed(n,plugin_says_no), drives both wheels at 4 rad/s for the first 2 s of simulated
 * time, then brakes. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sim/controller_c.h"

typedef struct {
  double period;
  int pending; /* requests to answer */
  char from[8][64];
} plugin;

static void* create(const char* config_json) {
  plugin* p = calloc(1, sizeof(plugin));
  p->period = 0.02;
  (void)config_json;
  return p;
}
static void destroy(void* self) { free(self); }
static double period_s(void* self) { return ((plugin*)self)->period; }
static void on_message(void* self, double t, const char* type, const char* id, const char* from, const char* to,
                       const char* payload) {
  plugin* p = self;
  (void)t; (void)to; (void)payload; (void)id;
  if (strcmp(type, "request") == 0 && p->pending < 8) {
    strncpy(p->from[p->pending], from, 63);
    p->pending++;
  }
}
static void step(void* self, const ct_sensor_view* v, ct_commands* out, void* engine, ct_send_fn send) {
  plugin* p = self;
  /* version 1 may send only from step */
  for (int i = 0; i < p->pending; ++i) send(engine, "reply", "moverobotfailed", p->from[i], "moverobotfailed(n,plugin_says_no)");
  p->pending = 0;
  const int driving = v->t < 2.0;
  out->wheel_left_rad_s = driving ? 4.0 : 0.0;
  out->wheel_right_rad_s = driving ? 4.0 : 0.0;
  out->brake = !driving;
}

static const ct_controller_api api = {1, create, destroy, period_s, on_message, step};
const ct_controller_api* cargotwin_controller_v1(void) { return &api; }
