cargotwin_library(scenarios)
list(FILTER srcs EXCLUDE REGEX "main\\.cpp$")
target_link_libraries(cargotwin_scenarios PUBLIC cargotwin::hold cargotwin::render CLI11::CLI11)
target_compile_definitions(cargotwin_scenarios PUBLIC CARGOTWIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
