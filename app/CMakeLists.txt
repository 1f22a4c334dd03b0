# app: the `cargotwin` command, on top of every folder (scenarios <- serve <- app)
add_executable(cargotwin main.cpp)
target_link_libraries(cargotwin PRIVATE cargotwin::scenarios cargotwin::serve)
cargotwin_target_options(cargotwin)
