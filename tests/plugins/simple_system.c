/* A cargo-level plug-in written from sim/system_c.h and docs/PLUGINS.md alone, with a policy
 * deliberately unlike the built-in cargo logic, so that the twin's judgement is seen to come from
 * the wire and the physics, not from the reference implementation:
 *   - one actor, "cargoservice", does everything (no cargorobot, no sonar watcher, no productservice);
 *   - the first load_product is accepted at once into SLOT4 (the built-in one would pick SLOT1 and ask
 *     the productservice first); its container is carried when a sonar reading below 15 cm comes,
 *     through basicrobot24's moverobot / setdirection and the gripper's take / release;
 *   - the second one is accepted into SLOT3, and then given up without ever moving: it frees the slot
 *     (slot_changed(SLOT3,free)), so the twin must judge it failed;
 *   - every later one is refused with refused(hold_full).
 * It knows the tf25 layout's poses from the layout table of docs/SYSTEM.md (it does not parse the
 * configuration). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sim/system_c.h"

typedef struct {
  ct_msg_type type;
  const char* id;
  const char* to;
  const char* payload;
  const char* ok;  /* the reply that completes the step */
} step_t;

static const step_t plan[] = {
    {CT_REQUEST, "moverobot", "basicrobot", "moverobot(0,4)", "moverobotdone"},
    {CT_REQUEST, "setdirection", "basicrobot", "dir(down)", "setdirectiondone"},
    {CT_REQUEST, "take_container", "gripper", "take(ioport)", "containertaken"},
    {CT_REQUEST, "moverobot", "basicrobot", "moverobot(4,3)", "moverobotdone"},
    {CT_REQUEST, "setdirection", "basicrobot", "dir(left)", "setdirectiondone"},
    {CT_REQUEST, "release_container", "gripper", "release(SLOT4)", "containerreleased"},
    {CT_REQUEST, "moverobot", "basicrobot", "moverobot(0,0)", "moverobotdone"},
    {CT_REQUEST, "setdirection", "basicrobot", "dir(down)", "setdirectiondone"},
};
enum { plan_len = sizeof plan / sizeof plan[0] };

typedef struct {
  int requests;      /* load_product requests seen */
  int carrying;      /* 1 once the plan started, 2 when it ended */
  int step;          /* index into plan */
  int give_up_slot3; /* the second request's slot is to be freed at the next tick */
} simple;

static void* create(const char* config_json, char* err, size_t err_len) {
  if (!config_json || !strstr(config_json, "\"layout\"")) {
    snprintf(err, err_len, "simple system: the configuration has no layout");
    return NULL;
  }
  return calloc(1, sizeof(simple));
}
static void destroy(void* self) { free(self); }
static double period_s(void* self) {
  (void)self;
  return 0.1;
}

static void issue(simple* s, void* ctx, ct_system_send_fn send) {
  const step_t* p = &plan[s->step];
  send(ctx, p->type, p->id, "cargoservice", p->to, p->payload);
}

static void on_message(void* self, const ct_message* m, void* ctx, ct_system_send_fn send) {
  simple* s = self;
  if (m->type == CT_REQUEST && strcmp(m->id, "load_product") == 0) {
    ++s->requests;
    if (s->requests == 1) {
      send(ctx, CT_EVENT, "slot_changed", "cargoservice", "none", "slot_changed(SLOT4,reserved)");
      send(ctx, CT_REPLY, "loadedProduct", "cargoservice", m->from, "slot(SLOT4)");
    } else if (s->requests == 2) {
      send(ctx, CT_EVENT, "slot_changed", "cargoservice", "none", "slot_changed(SLOT3,reserved)");
      send(ctx, CT_REPLY, "loadedProduct", "cargoservice", m->from, "slot(SLOT3)");
      s->give_up_slot3 = 1;
    } else {
      send(ctx, CT_REPLY, "loadRefused", "cargoservice", m->from, "refused(hold_full)");
    }
    return;
  }
  if (m->type == CT_EVENT && strcmp(m->id, "sonardata") == 0) {
    /* distance(D): a container in the port, once the first request was accepted */
    double d = 1e9;
    if (sscanf(m->payload, "distance(%lf)", &d) == 1 && d < 15.0 && s->requests >= 1 && s->carrying == 0) {
      s->carrying = 1;
      s->step = 0;
      issue(s, ctx, send);
    }
    return;
  }
  if (m->type == CT_REPLY && s->carrying == 1) {
    if (strcmp(m->id, plan[s->step].ok) != 0) {
      /* anything else is a failure: give the slot back and stop */
      s->carrying = 2;
      send(ctx, CT_EVENT, "slot_changed", "cargoservice", "none", "slot_changed(SLOT4,free)");
      return;
    }
    if (++s->step == plan_len) {
      s->carrying = 2;
      send(ctx, CT_EVENT, "slot_changed", "cargoservice", "none", "slot_changed(SLOT4,occupied)");
      return;
    }
    issue(s, ctx, send);
  }
}

static void tick(void* self, double t, void* ctx, ct_system_send_fn send) {
  simple* s = self;
  (void)t;
  if (s->give_up_slot3) {
    s->give_up_slot3 = 0;
    send(ctx, CT_EVENT, "slot_changed", "cargoservice", "none", "slot_changed(SLOT3,free)");
  }
}

static const ct_system_api api = {sizeof(ct_system_api), CT_SYSTEM_ABI_VERSION, "cargoservice\0", create, destroy,
                                  period_s, on_message, tick};
const ct_system_api* cargotwin_system_v1(void) { return &api; }
