cargotwin_library(hold)
target_link_libraries(cargotwin_hold PUBLIC cargotwin::robot cargotwin::sim)
# the built-in cargo logic as a cargo-level plug-in: build/libcargo.so, for `cargotwin run --system`
add_library(cargo MODULE plugin/cargo_plugin.cpp)
target_link_libraries(cargo PRIVATE cargotwin::hold)
set_target_properties(cargo PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR} CXX_VISIBILITY_PRESET hidden)
cargotwin_target_options(cargo)
