# wire: the QAK wire (docs/QAK-WIRE.md): the line codec, the TCP contexts (POSIX sockets and
# poll(2), one I/O thread), and basicrobot24's context logic as a socket-free state machine.
# Depends on sim only (its MsgType), so that the scenario runner can plug it in without a cycle; libmosquitto for MQTT.
find_package(Threads REQUIRED)
cargotwin_library(wire)
target_link_libraries(cargotwin_wire PUBLIC cargotwin::sim Threads::Threads)
# QAK events over MQTT (wire/mqtt.hpp): Debian's libmosquitto, the client side
find_package(PkgConfig REQUIRED)
pkg_check_modules(MOSQUITTO REQUIRED IMPORTED_TARGET libmosquitto)
target_link_libraries(cargotwin_wire PUBLIC PkgConfig::MOSQUITTO)
