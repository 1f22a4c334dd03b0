#pragma once
// Test helpers shared by the cargo actors' tests: the tf25 layout built by hand (no layout file,
// no parser), an actor that records what it receives, and views of the bus log.
#include <string>
#include <vector>

#include "hold/layout.hpp"
#include "sim/bus.hpp"

namespace cargotwin::hold::testing {

// tf25 as docs/SYSTEM.md, "The hold" draws it. The slots are listed out of name order on purpose: assignment must
// follow the names, not the file.
inline LayoutDef tf25_by_hand() {
  LayoutDef L;
  L.name = "tf25";
  L.cell_m = 0.5;
  L.cols = 7;
  L.rows = 6;
  L.map = {"r111111", "11XX111", "1111X11", "11XX111", "1111111", "XXXXXXX"};
  L.home = {0, 0};
  L.home_facing = Dir::down;
  L.ioport_cell = {0, 5};
  L.ioport_pickup = {0, 4};
  L.ioport_facing = Dir::down;
  L.slots = {
      SlotDef{"SLOT3", {2, 3}, GridCell{1, 3}, Dir::right, false},
      SlotDef{"SLOT5", {4, 2}, std::nullopt, Dir::right, true},
      SlotDef{"SLOT2", {3, 1}, GridCell{4, 1}, Dir::left, false},
      SlotDef{"SLOT4", {3, 3}, GridCell{4, 3}, Dir::left, false},
      SlotDef{"SLOT1", {2, 1}, GridCell{1, 1}, Dir::right, false},
  };
  return L;
}

// an actor that only records what it receives (a client, a GUI)
class Recorder : public sim::Actor {
 public:
  explicit Recorder(std::string n) : name_(std::move(n)) {}
  const std::string& name() const override { return name_; }
  void on_message(const sim::Message& m, sim::Bus&) override { got.push_back(m); }
  std::vector<sim::Message> got;
  // "id: payload" of the messages addressed to it (events excluded)
  std::vector<std::string> replies() const {
    std::vector<std::string> v;
    for (const auto& m : got)
      if (m.type != sim::MsgType::event) v.push_back(m.id + ": " + m.payload);
    return v;
  }

 private:
  std::string name_;
};

// "id: payload" of every logged message with that id (any sender)
inline std::vector<std::string> logged(const sim::Bus& bus, const std::string& id) {
  std::vector<std::string> v;
  for (const auto& m : bus.log())
    if (m.id == id) v.push_back(m.id + ": " + m.payload);
  return v;
}

// sequence number of the first logged message with that id and payload (0 if none)
inline std::uint64_t seq_of(const sim::Bus& bus, const std::string& id, const std::string& payload) {
  for (const auto& m : bus.log())
    if (m.id == id && m.payload == payload) return m.seq;
  return 0;
}

// "id: payload" of the events in the log, from a given sequence number on
inline std::vector<std::string> events_since(const sim::Bus& bus, std::uint64_t from_seq) {
  std::vector<std::string> v;
  for (const auto& m : bus.log())
    if (m.seq >= from_seq && m.type == sim::MsgType::event) v.push_back(m.id + ": " + m.payload);
  return v;
}

}  // namespace cargotwin::hold::testing
