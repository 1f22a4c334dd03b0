cargotwin_library(robot)
target_link_libraries(cargotwin_robot PUBLIC cargotwin::sim)
