find_package(Catch2 2 REQUIRED)
include(Catch)
add_library(cargotwin_catch_main STATIC catch_main.cpp)
target_link_libraries(cargotwin_catch_main PUBLIC Catch2::Catch2)

# one test executable per source folder, mirroring it: tests/<folder>/*_test.cpp -> test_<folder>
foreach(folder sim robot hold render scenarios serve)
  file(GLOB tsrcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp)
  if(tsrcs)
    add_executable(test_${folder} ${tsrcs})
    target_link_libraries(test_${folder} PRIVATE cargotwin_catch_main cargotwin::${folder})
    # the robot's physics tests drive it in the hold's world (hold depends on robot)
    if(folder STREQUAL "robot")
      target_link_libraries(test_${folder} PRIVATE cargotwin::hold)
    endif()
    # the server's tests talk to it over loopback with cpp-httplib's client
    if(folder STREQUAL "serve")
      target_link_libraries(test_${folder} PRIVATE PkgConfig::HTTPLIB)
    endif()
    if(TARGET cargotwin_scenarios AND folder STREQUAL "scenarios")
      target_link_libraries(test_${folder} PRIVATE cargotwin::scenarios)
    endif()
    target_compile_definitions(test_${folder} PRIVATE CARGOTWIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                               CARGOTWIN_BINARY_DIR="${PROJECT_BINARY_DIR}")
    cargotwin_target_options(test_${folder})
    catch_discover_tests(test_${folder} TEST_PREFIX "${folder}/")
  endif()
endforeach()

# the catalog: every scenario file is a test of its own (exit 0 = every expectation held, no invariant broken)
file(GLOB_RECURSE catalog_files CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/scenarios/catalog/*.json)
foreach(f ${catalog_files})
  file(RELATIVE_PATH rel ${PROJECT_SOURCE_DIR}/scenarios/catalog ${f})
  string(REGEX REPLACE "\\.json$" "" rel ${rel})
  add_test(NAME catalog/${rel} COMMAND cargotwin run ${f} --out ${PROJECT_BINARY_DIR}/catalog-out/${rel} --quiet)
endforeach()

# a controller compiled separately (C, a shared library), loaded by the twin through the C entry point
add_library(test_plugin_controller MODULE sim/plugin_controller.c)
target_include_directories(test_plugin_controller PRIVATE ${PROJECT_SOURCE_DIR})
set_target_properties(test_plugin_controller PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
# a broken controller (NaN wheel speeds): the guard rails must end its run as failed, with the reason
add_library(test_nan_controller MODULE scenarios/nan_controller.c)
target_include_directories(test_nan_controller PRIVATE ${PROJECT_SOURCE_DIR})
set_target_properties(test_nan_controller PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
if(TARGET test_scenarios)
  add_dependencies(test_scenarios cargotwin test_plugin_controller test_nan_controller)
endif()

# libFuzzer targets (CARGOTWIN_FUZZ=ON, clang only)
if(CARGOTWIN_FUZZ)
  add_subdirectory(fuzz)
endif()

# the browser test of `cargotwin serve`: Debian's chromium driven by playwright-core (both installed
# by scripts/setup.sh --tests: apt-get and `npm ci`); screenshots in build/serve-e2e/
find_program(CARGOTWIN_NODE node)
add_test(NAME serve/e2e-browser
         COMMAND ${CARGOTWIN_NODE} ${PROJECT_SOURCE_DIR}/tests/serve/e2e.mjs $<TARGET_FILE:cargotwin>
                 ${PROJECT_SOURCE_DIR}/tests/serve/data/empty-hold.json ${PROJECT_BINARY_DIR}/serve-e2e)
# alone: it runs the twin in real time beside a browser, and the wall-clock tests of batch must not share the cores with it
set_tests_properties(serve/e2e-browser PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
