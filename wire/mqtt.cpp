#include "wire/mqtt.hpp"

#include <mosquitto.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <utility>

namespace cargotwin::wire {

namespace {
std::once_flag g_init;
}

struct Mqtt::Impl {
  mosquitto* m = nullptr;
  std::vector<std::string> topics;
  mutable std::mutex mu;
  std::vector<MqttReceived> inbox;
  std::vector<std::string> notes;
  bool up = false;
  int acks_wanted = 0, acks = 0;
  // until the first connection: libmosquitto's network thread retries a lost connection, but not a
  // first connect that failed (a broker not up yet), so that one is retried here
  std::thread first;
  std::atomic<bool> stopping{false};
  bool loop_started = false;

  static void on_connect(mosquitto* m, void* self, int rc) {
    auto* s = static_cast<Impl*>(self);
    {
      std::lock_guard lk(s->mu);
      s->notes.push_back(rc == 0 ? "connected to the MQTT broker" : std::string("the MQTT broker refused the connection: ") + mosquitto_connack_string(rc));
      s->up = rc == 0;
      s->acks = 0;
      s->acks_wanted = static_cast<int>(s->topics.size());
    }
    // (re)subscribe on every connect: a broker restarted without persistence forgets subscriptions
    if (rc == 0)
      for (const auto& t : s->topics) mosquitto_subscribe(m, nullptr, t.c_str(), 1);
  }
  static void on_disconnect(mosquitto*, void* self, int rc) {
    auto* s = static_cast<Impl*>(self);
    std::lock_guard lk(s->mu);
    s->up = false;
    s->notes.push_back(rc == 0 ? "disconnected from the MQTT broker" : std::string("lost the MQTT broker (") + mosquitto_strerror(rc) + "); retrying every second");
  }
  static void on_subscribe(mosquitto*, void* self, int, int, const int*) {
    auto* s = static_cast<Impl*>(self);
    std::lock_guard lk(s->mu);
    ++s->acks;
  }
  static void on_message(mosquitto*, void* self, const mosquitto_message* msg) {
    auto* s = static_cast<Impl*>(self);
    std::string line(static_cast<const char*>(msg->payload), static_cast<std::size_t>(msg->payloadlen > 0 ? msg->payloadlen : 0));
    // a publisher may end its line as it would on TCP
    while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
    std::lock_guard lk(s->mu);
    if (s->inbox.size() < 100000) s->inbox.push_back({msg->topic ? msg->topic : "", std::move(line)});
  }
};

Mqtt::Mqtt(const std::string& host, int port, const std::string& client_id, std::vector<std::string> subscribe) : impl_(std::make_unique<Impl>()) {
  std::call_once(g_init, [] { mosquitto_lib_init(); });
  impl_->topics = std::move(subscribe);
  impl_->m = mosquitto_new(client_id.c_str(), true, impl_.get());
  if (!impl_->m) throw MqttError("MQTT: cannot create a client (libmosquitto: out of memory or a bad client id '" + client_id + "')");
  mosquitto_connect_callback_set(impl_->m, &Impl::on_connect);
  mosquitto_disconnect_callback_set(impl_->m, &Impl::on_disconnect);
  mosquitto_subscribe_callback_set(impl_->m, &Impl::on_subscribe);
  mosquitto_message_callback_set(impl_->m, &Impl::on_message);
  mosquitto_reconnect_delay_set(impl_->m, 1, 1, false);
  // a host name that does not resolve is a mistake in the options, not a broker that is down
  int rc = mosquitto_connect(impl_->m, host.c_str(), port, 30);
  if (rc == MOSQ_ERR_EAI || rc == MOSQ_ERR_INVAL) {
    const std::string why = rc == MOSQ_ERR_EAI ? "the host name does not resolve" : mosquitto_strerror(rc);
    mosquitto_destroy(impl_->m);
    throw MqttError("MQTT: cannot connect to " + host + ":" + std::to_string(port) + ": " + why);
  }
  if (rc == MOSQ_ERR_SUCCESS) {
    rc = mosquitto_loop_start(impl_->m);
    if (rc != MOSQ_ERR_SUCCESS) {
      mosquitto_destroy(impl_->m);
      throw MqttError(std::string("MQTT: cannot start the network thread: ") + mosquitto_strerror(rc));
    }
    impl_->loop_started = true;
    return;
  }
  impl_->notes.push_back("the MQTT broker at " + host + ":" + std::to_string(port) + " is not reachable yet; retrying every second");
  Impl* self = impl_.get();
  impl_->first = std::thread([self, host, port] {
    while (!self->stopping.load()) {
      for (int i = 0; i < 20 && !self->stopping.load(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (self->stopping.load()) return;
      if (mosquitto_connect(self->m, host.c_str(), port, 30) == MOSQ_ERR_SUCCESS) {
        if (mosquitto_loop_start(self->m) == MOSQ_ERR_SUCCESS) {
          std::lock_guard lk(self->mu);
          self->loop_started = true;
        }
        return;
      }
    }
  });
}

Mqtt::~Mqtt() {
  impl_->stopping.store(true);
  if (impl_->first.joinable()) impl_->first.join();
  mosquitto_disconnect(impl_->m);
  if (impl_->loop_started) mosquitto_loop_stop(impl_->m, true);
  mosquitto_destroy(impl_->m);
}

bool Mqtt::publish(const std::string& topic, const std::string& line) {
  return mosquitto_publish(impl_->m, nullptr, topic.c_str(), static_cast<int>(line.size()), line.data(), 1, false) == MOSQ_ERR_SUCCESS;
}

std::vector<MqttReceived> Mqtt::drain() {
  std::lock_guard lk(impl_->mu);
  return std::exchange(impl_->inbox, {});
}

bool Mqtt::connected() const {
  std::lock_guard lk(impl_->mu);
  return impl_->up;
}

bool Mqtt::subscribed() const {
  std::lock_guard lk(impl_->mu);
  return impl_->up && impl_->acks >= impl_->acks_wanted;
}

std::vector<std::string> Mqtt::take_notes() {
  std::lock_guard lk(impl_->mu);
  return std::exchange(impl_->notes, {});
}

}  // namespace cargotwin::wire
