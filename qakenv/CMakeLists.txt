# qakenv: the twin as the environment of an external QAK system (docs/QAK-WIRE.md §7): the wire's
# listeners and connections (wire/) over the twin's hold and robot (hold/, robot/).
cargotwin_library(qakenv)
target_link_libraries(cargotwin_qakenv PUBLIC cargotwin::hold cargotwin::wire)
