cargotwin_library(render)
target_link_libraries(cargotwin_render PUBLIC cargotwin::sim)
