cargotwin_library(sim)
target_link_libraries(cargotwin_sim PUBLIC PkgConfig::BULLET nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
