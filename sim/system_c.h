/* cargotwin's cargo-level plug-in: the system under test as a shared library that only exchanges
 * messages with the twin. Plain C; with sim/ct_message.h (which it includes) it is all a team needs.
 *
 * What is on each side (docs/PLUGINS.md tells the whole story):
 *   the twin (environment): the physical hold and robot, the motion layer `basicrobot`, the
 *     `productservice`, the sonar device `sonar`, the LED device `led`, and the test actor `client`
 *     that sends load_product requests.
 *   the library (system under test): cargoservice, cargorobot and the actor that watches the sonar
 *     readings, or whatever actors the team has; it declares their names in `actors`.
 *
 * The library exports one function:
 *     const ct_system_api* cargotwin_system_v1(void);
 * returning a table that stays valid while the library is loaded. The twin then:
 *   1. calls create(config_json, err, err_len) once. config_json is a JSON object:
 *        {"layout": {...the hold's layout, the scenario format's layout object...},
 *         "max_load_kg": 500, "dfree_cm": 30, "product_timeout_s": 5, "controller_hz": 50}
 *      A NULL result refuses the configuration; the library writes why into err (NUL-terminated,
 *      at most err_len bytes including the NUL) and the run stops with that text.
 *   2. attaches one actor to its message bus per name in `actors` (a NUL-separated list ended by an
 *      empty name, e.g. "cargoservice\0cargorobot\0sonarwatcher\0"), in that order. Events are
 *      delivered to actors in attach order, so this order is part of the system's behaviour.
 *   3. every period_s(self) of simulated time calls tick(self, t, ctx, send);
 *      and for every message that reaches one of those actors calls
 *      on_message(self, msg, ctx, send): a request, dispatch or reply whose receiver is that actor,
 *      or an event sent by anyone else (an event reaches each of the library's actors once, except
 *      the one that sent it: msg->receiver tells which of them it reaches this time).
 *   4. calls destroy(self) at the end of the run.
 * The library answers only by calling send(ctx, type, id, from, to, payload), from on_message or
 * tick (never from another thread, never after the call returned):
 *   type    one of CT_REQUEST, CT_REPLY, CT_DISPATCH, CT_EVENT
 *   id      the message name, e.g. "loadedProduct"
 *   from    one of the library's actor names (anything else is dropped with a warning in the report)
 *   to      the receiver (ignored for events, which go to every other actor)
 *   payload the content term as the QAK framework prints it, e.g. "slot(SLOT1)"
 * A message sent is logged at once (events.jsonl) and delivered in the same controller tick, after
 * the ones already queued. All strings are UTF-8 and NUL-terminated; the ones the twin passes are
 * valid only during the call. Times are simulated seconds. The twin calls the library from one
 * thread. The message forms the twin's side sends and expects are in docs/MESSAGES.md.
 *
 * Growing the interface: ct_system_api.size and ct_message.size hold sizeof of the struct the
 * other side was built with; fields are only ever appended, so a reader checks size before reading
 * a field added later. */
#ifndef CARGOTWIN_SYSTEM_C_H
#define CARGOTWIN_SYSTEM_C_H
#include <stddef.h>

#include "sim/ct_message.h"
#ifdef __cplusplus
extern "C" {
#endif

#define CT_SYSTEM_ABI_VERSION 1


typedef void (*ct_system_send_fn)(void* ctx, ct_msg_type type, const char* id, const char* from, const char* to,
                                  const char* payload);

typedef struct ct_system_api {
  size_t size;          /* sizeof(ct_system_api) of the library */
  int abi_version;      /* CT_SYSTEM_ABI_VERSION */
  const char* actors;   /* NUL-separated actor names, ended by an empty one */
  void* (*create)(const char* config_json, char* err, size_t err_len);
  void (*destroy)(void* self);
  double (*period_s)(void* self);
  void (*on_message)(void* self, const ct_message* msg, void* ctx, ct_system_send_fn send);
  void (*tick)(void* self, double t, void* ctx, ct_system_send_fn send);
} ct_system_api;

typedef const ct_system_api* (*ct_system_entry_fn)(void);

#ifdef __cplusplus
}
#endif
#endif
