#include "sim/bus.hpp"

#include <algorithm>
#include <stdexcept>

namespace cargotwin::sim {

std::string_view to_string(MsgType t) {
  switch (t) {
    case MsgType::request: return "request";
    case MsgType::reply: return "reply";
    case MsgType::dispatch: return "dispatch";
    case MsgType::event: return "event";
  }
  return "dispatch";
}

std::string Message::qak() const {
  std::string s = "msg(";
  s += id; s += ','; s += to_string(type); s += ','; s += from; s += ','; s += to; s += ',';
  s += payload; s += ','; s += std::to_string(seq); s += ')';
  return s;
}

void Bus::attach(Actor* a) {
  if (has(a->name())) throw std::logic_error("bus: actor '" + a->name() + "' attached twice");
  actors_.push_back(a);
}

void Bus::detach(const std::string& name) {
  std::erase_if(actors_, [&](Actor* a) { return a->name() == name; });
}

bool Bus::has(const std::string& name) const {
  for (auto* a : actors_)
    if (a->name() == name) return true;
  return false;
}

std::uint64_t Bus::send(MsgType type, std::string id, std::string from, std::string to, std::string payload) {
  Message m;
  m.t = now_;
  m.seq = next_seq_++;
  m.type = type;
  m.id = std::move(id);
  m.from = std::move(from);
  m.to = std::move(to);
  m.payload = std::move(payload);
  log_.push_back(std::move(m));
  queue_.push_back(log_.size() - 1);
  for (auto& f : observers_) f(log_.back());
  return log_.back().seq;
}

std::size_t Bus::forget(std::size_t keep) {
  if (log_.size() <= keep) return 0;
  std::size_t n = log_.size() - keep;
  // a message still queued stays, with everything after it
  for (const std::size_t i : queue_) n = std::min(n, i);
  log_.erase(log_.begin(), log_.begin() + static_cast<std::ptrdiff_t>(n));
  for (auto& i : queue_) i -= n;
  forgotten_ += n;
  return n;
}

std::size_t Bus::deliver() {
  std::size_t n = 0;
  while (!queue_.empty()) {
    if (++n > max_per_round) throw std::logic_error("bus: more than max_per_round messages in one round (a message loop)");
    // copy: delivering may append to log_ and invalidate references
    const Message m = log_[queue_.front()];
    queue_.pop_front();
    if (m.type == MsgType::event) {
      // snapshot the receivers: an actor may attach/detach while handling
      const auto receivers = actors_;
      for (auto* a : receivers)
        if (a->name() != m.from) a->on_message(m, *this);
    } else {
      for (auto* a : actors_)
        if (a->name() == m.to) {
          a->on_message(m, *this);
          break;
        }
    }
  }
  return n;
}

}  // namespace cargotwin::sim
