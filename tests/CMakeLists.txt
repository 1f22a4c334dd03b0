find_package(Catch2 2 REQUIRED)
include(Catch)
add_library(cargotwin_catch_main STATIC catch_main.cpp)
target_link_libraries(cargotwin_catch_main PUBLIC Catch2::Catch2)

# one test executable per source folder, mirroring it: tests/<folder>/*_test.cpp -> test_<folder>
foreach(folder sim robot hold render scenarios serve wire wenv)
  file(GLOB tsrcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp)
  if(tsrcs)
    add_executable(test_${folder} ${tsrcs})
    target_link_libraries(test_${folder} PRIVATE cargotwin_catch_main cargotwin::${folder})
    # the robot's physics tests drive it in the hold's world (hold depends on robot)
    if(folder STREQUAL "robot")
      target_link_libraries(test_${folder} PRIVATE cargotwin::hold)
    endif()
    # the wire's fake motion plans with the robot's planner
    if(folder STREQUAL "wire")
      target_link_libraries(test_${folder} PRIVATE cargotwin::robot)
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
add_library(test_plugin_controller_v2 MODULE sim/plugin_controller_v2.c)
target_include_directories(test_plugin_controller_v2 PRIVATE ${PROJECT_SOURCE_DIR})
set_target_properties(test_plugin_controller_v2 PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
# a broken controller (NaN wheel speeds): the guard rails must end its run as failed, with the reason
add_library(test_nan_controller MODULE scenarios/nan_controller.c)
target_include_directories(test_nan_controller PRIVATE ${PROJECT_SOURCE_DIR})
set_target_properties(test_nan_controller PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
if(TARGET test_scenarios)
  add_dependencies(test_scenarios cargotwin test_plugin_controller test_plugin_controller_v2 test_nan_controller)
endif()

# the QAK wire from a second, independent client: a Python script (standard library only) talks to
# a small TCP context serving basicrobot24's logic over a timed fake motion (not the physical robot)
add_executable(wire_basicrobot_demo wire/basicrobot_demo.cpp)
target_link_libraries(wire_basicrobot_demo PRIVATE cargotwin::wire cargotwin::robot)
target_include_directories(wire_basicrobot_demo PRIVATE ${PROJECT_SOURCE_DIR})
cargotwin_target_options(wire_basicrobot_demo)
find_program(CARGOTWIN_PYTHON3 python3)
if(CARGOTWIN_PYTHON3)
  add_test(NAME wire/python-client COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/wire/basicrobot_client.py
                                            $<TARGET_FILE:wire_basicrobot_demo>)
else()
  # no python3: a skip on a developer's machine, a failure in CI (env CI set)
  add_test(NAME wire/python-client COMMAND sh -c "echo 'wire/python-client: python3 not found (scripts/setup.sh installs it)'; [ -n \"$CI\" ] && exit 1; exit 77")
  set_tests_properties(wire/python-client PROPERTIES SKIP_RETURN_CODE 77)
endif()
set_tests_properties(wire/python-client PROPERTIES TIMEOUT 120)
if(TARGET test_wire)
  add_dependencies(test_wire wire_basicrobot_demo)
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

# the soak test of `cargotwin serve` (tests/serve/soak.py): 40 simulated minutes (15 of warm-up) at 20x of a scenario
# that keeps registering, loading and removing containers; fails when VmRSS grows more than 10 %
# after the warm-up or the pace falls below 95 % of 20x. Alone: the pace is a wall-clock figure
if(CARGOTWIN_PYTHON3)
  add_test(NAME serve/soak COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/serve/soak.py $<TARGET_FILE:cargotwin>
                                   ${PROJECT_BINARY_DIR}/serve-soak --sim-minutes 40 --warmup-minutes 15)
else()
  add_test(NAME serve/soak COMMAND sh -c "echo 'serve/soak: python3 not found (scripts/setup.sh installs it)'; [ -n \"$CI\" ] && exit 1; exit 77")
  set_tests_properties(serve/soak PROPERTIES SKIP_RETURN_CODE 77)
endif()
set_tests_properties(serve/soak PROPERTIES TIMEOUT 400 RUN_SERIAL TRUE)

# the built-in cargo logic loaded as the cargo-level plug-in (build/libcargo.so) gives the same
# events.jsonl, report and state hash as in process, over the whole catalog
add_test(NAME catalog-as-library
         COMMAND ${CMAKE_COMMAND} -DCARGOTWIN=$<TARGET_FILE:cargotwin> -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DMODE=library
                 -DSYSTEM=$<TARGET_FILE:cargo> -DOUT=${PROJECT_BINARY_DIR}/catalog-as-library -P ${PROJECT_SOURCE_DIR}/tests/golden/catalog.cmake)
set_tests_properties(catalog-as-library PROPERTIES TIMEOUT 1200)
# determinism pinned: every catalog scenario's state hash is the golden file's
add_test(NAME catalog-golden-hashes
         COMMAND ${CMAKE_COMMAND} -DCARGOTWIN=$<TARGET_FILE:cargotwin> -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DMODE=golden
                 -DOUT=${PROJECT_BINARY_DIR}/catalog-golden -P ${PROJECT_SOURCE_DIR}/tests/golden/catalog.cmake)
set_tests_properties(catalog-golden-hashes PROPERTIES TIMEOUT 1200)

# a cargo-level plug-in written from the headers alone, with a policy unlike the built-in one
add_library(test_simple_system MODULE plugins/simple_system.c)
target_include_directories(test_simple_system PRIVATE ${PROJECT_SOURCE_DIR})
set_target_properties(test_simple_system PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
if(TARGET test_scenarios)
  add_dependencies(test_scenarios cargo test_simple_system)
endif()
# the folders' layering holds: no include goes up (tests/layering.cmake)
add_test(NAME layering COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${PROJECT_SOURCE_DIR}/tests/layering.cmake)
# the WEnv endpoint (issue 16) driven by an independent client (node + npm ws, tests/wenv/wenv_client.mjs):
# basicrobot24's plan "wwlw", an alarm, a wall, hostile input (plan); a 500 kg container taken and set
# down by the environment (loaded). Real time (the twin paces itself to 1x): run alone. Exit 77 (ws
# missing, CI unset) is a skip; with CI set the client fails instead.
foreach(mode plan loaded)
  add_test(NAME wenv/client-${mode}
           COMMAND ${CARGOTWIN_NODE} ${PROJECT_SOURCE_DIR}/tests/wenv/wenv_client.mjs $<TARGET_FILE:cargotwin>
                   ${PROJECT_SOURCE_DIR}/tests/wenv/data/wenv-$<IF:$<STREQUAL:${mode},plan>,hold,loaded>.json
                   ${PROJECT_BINARY_DIR}/wenv-${mode} ${mode})
  set_tests_properties(wenv/client-${mode} PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE SKIP_RETURN_CODE 77
                       WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endforeach()
