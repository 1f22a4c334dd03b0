#include "wire/context.hpp"

#include <algorithm>

namespace cargotwin::wire {

bool ContextActors::has(const std::string& actor) const { return std::find(actors_.begin(), actors_.end(), actor) != actors_.end(); }

Routed ContextActors::route(const QakMsg& m) const {
  if (m.type == MsgType::event) return {Route::event, ""};
  if (has(m.receiver)) return {Route::actor, ""};
  std::string names;
  for (const auto& a : actors_) names += (names.empty() ? "" : ", ") + a;
  return {Route::unknown_receiver, "no actor " + m.receiver + " in context " + context_ + " (it has " + names + "); the " +
                                       std::string(type_name(m.type)) + " " + m.id + " from " + m.sender + " is dropped"};
}

}  // namespace cargotwin::wire
