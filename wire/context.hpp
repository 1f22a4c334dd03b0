#pragma once
// A QAK context's routing rule, apart from any socket: a request or dispatch goes to the actor
// named RECEIVER; an event goes to every actor of the context (RECEIVER is `none`). A message to an
// actor the context does not have is a wire_error: a real context retries for ~5 s and drops it,
// answering nothing; the twin drops it at once and says why.
#include <string>
#include <vector>

#include "wire/qak.hpp"

namespace cargotwin::wire {

enum class Route { actor, event, unknown_receiver };

struct Routed {
  Route route = Route::actor;
  std::string reason;  // unknown_receiver: what is wrong and which actors there are
};

class ContextActors {
 public:
  ContextActors(std::string context, std::vector<std::string> actors) : context_(std::move(context)), actors_(std::move(actors)) {}
  const std::string& context() const { return context_; }
  bool has(const std::string& actor) const;
  Routed route(const QakMsg& m) const;

 private:
  std::string context_;
  std::vector<std::string> actors_;
};

}  // namespace cargotwin::wire
