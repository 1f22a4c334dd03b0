#pragma once
// How a load request stands, in words shared by the built-in cargoservice (hold/cargoservice.hpp),
// which runs the request, and the scenarios' observer (scenarios/observer.hpp), which judges the
// same request from the messages alone: one type each, named in outputs by to_string.
namespace cargotwin::hold {

// how a request ended (or that it has not)
enum class Outcome { loaded, rejected, failed, pending };
inline const char* to_string(Outcome o) {
  switch (o) {
    case Outcome::loaded: return "loaded";
    case Outcome::rejected: return "rejected";
    case Outcome::failed: return "failed";
    case Outcome::pending: return "pending";
  }
  return "pending";
}

// what a pending request waits for
enum class Waiting { queued, product_lookup, waiting_container, moving };
inline const char* to_string(Waiting w) {
  switch (w) {
    case Waiting::queued: return "queued";
    case Waiting::product_lookup: return "product_lookup";
    case Waiting::waiting_container: return "waiting_container";
    case Waiting::moving: return "moving";
  }
  return "queued";
}

}  // namespace cargotwin::hold
