cargotwin_library(hold)
target_link_libraries(cargotwin_hold PUBLIC cargotwin::robot cargotwin::sim)
