/* The message as both cargotwin plug-in levels see it (sim/system_c.h, sim/controller_c.h).
 * Plain C. All strings UTF-8, NUL-terminated, valid only during the call that passes them. */
#ifndef CARGOTWIN_CT_MESSAGE_H
#define CARGOTWIN_CT_MESSAGE_H
#include <stddef.h>
#ifdef __cplusplus
extern "C" {
#endif

typedef enum ct_msg_type { CT_REQUEST = 0, CT_REPLY = 1, CT_DISPATCH = 2, CT_EVENT = 3 } ct_msg_type;

typedef struct ct_message {
  size_t size;            /* sizeof(ct_message) of the twin: fields are only appended, check before reading a later one */
  double t;               /* simulated time it was sent, s */
  unsigned long long seq; /* the bus's sequence number */
  ct_msg_type type;
  const char* id;         /* e.g. "load_product" */
  const char* from;       /* sender actor */
  const char* to;         /* receiver actor; "none" for events */
  const char* payload;    /* e.g. "product(17)" */
  const char* receiver;   /* which of the library's actors this delivery is for */
  double now;             /* simulated time of the delivery, s (the time a message sent now will carry) */
} ct_message;

#ifdef __cplusplus
}
#endif
#endif
