#include "wenv/link.hpp"

#include <chrono>

namespace cargotwin::wenv {

const char* to_string(Origin o) { return o == Origin::http ? "http" : "websocket"; }

void Waiter::answer(const std::string& text) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (answer_) return;  // the first answer is the one the client gets
    answer_ = text;
  }
  cv_.notify_all();
}

std::optional<std::string> Waiter::wait(double timeout_s) {
  std::unique_lock<std::mutex> lk(mu_);
  cv_.wait_for(lk, std::chrono::duration<double>(timeout_s), [&] { return answer_.has_value(); });
  return answer_;
}

bool Link::push(Incoming in) {
  std::lock_guard<std::mutex> lk(mu_);
  // a disconnect is always taken: it may be what stops a move that would otherwise run on
  if (inbox_.size() >= max_inbox && in.kind != Incoming::disconnect) {
    ++refused_;
    return false;
  }
  inbox_.push_back(std::move(in));
  return true;
}

std::vector<Incoming> Link::take() {
  std::lock_guard<std::mutex> lk(mu_);
  std::vector<Incoming> out(std::make_move_iterator(inbox_.begin()), std::make_move_iterator(inbox_.end()));
  inbox_.clear();
  return out;
}

std::size_t Link::refused() const {
  std::lock_guard<std::mutex> lk(mu_);
  return refused_;
}

void Link::set_websocket(std::function<void(const std::string&)> broadcast, std::function<void(std::uint64_t, const std::string&)> unicast) {
  std::lock_guard<std::mutex> lk(mu_);
  broadcast_ = std::move(broadcast);
  unicast_ = std::move(unicast);
}

void Link::broadcast(const std::string& text) const {
  std::function<void(const std::string&)> f;
  {
    std::lock_guard<std::mutex> lk(mu_);
    f = broadcast_;
  }
  if (f) f(text);
}

void Link::send_to(std::uint64_t client, const std::string& text) const {
  std::function<void(std::uint64_t, const std::string&)> f;
  {
    std::lock_guard<std::mutex> lk(mu_);
    f = unicast_;
  }
  if (f) f(client, text);
}

void Link::publish(std::string state_json) {
  std::lock_guard<std::mutex> lk(mu_);
  state_ = std::move(state_json);
}

std::string Link::state() const {
  std::lock_guard<std::mutex> lk(mu_);
  return state_;
}

}  // namespace cargotwin::wenv
