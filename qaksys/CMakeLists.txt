# qaksys: the reference external system (docs/QAK-SYSTEM.md): the built-in cargo logic (hold/) as a
# QAK context of its own that speaks only the wire (wire/). Above hold and wire; scenarios registers
# its subcommand.
cargotwin_library(qaksys)
target_link_libraries(cargotwin_qaksys PUBLIC cargotwin::hold cargotwin::wire CLI11::CLI11)
