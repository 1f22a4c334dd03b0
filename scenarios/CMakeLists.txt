# the default day is the catalog file, embedded at configure time
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/catalog/default-day.json)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/catalog/default-day.json CARGOTWIN_DEFAULT_DAY)
configure_file(default_day.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/default_day.cpp @ONLY)

cargotwin_library(scenarios)
target_sources(cargotwin_scenarios PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/default_day.cpp)
target_link_libraries(cargotwin_scenarios PUBLIC cargotwin::hold cargotwin::render cargotwin::wenv cargotwin::qaksys cargotwin::qakenv CLI11::CLI11)
target_compile_definitions(cargotwin_scenarios PUBLIC CARGOTWIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
