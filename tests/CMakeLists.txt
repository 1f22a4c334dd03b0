find_package(Catch2 2 REQUIRED)
include(Catch)
add_library(cargotwin_catch_main STATIC catch_main.cpp)
target_link_libraries(cargotwin_catch_main PUBLIC Catch2::Catch2)
# the tests' precompiled headers: the libraries' set and Catch2 (catch_main.cpp itself must not use it:
# it defines CATCH_CONFIG_MAIN before including Catch2)
if(CARGOTWIN_PCH)
  add_executable(cargotwin_test_pch ${PROJECT_SOURCE_DIR}/cmake/pch.cpp)
  target_link_libraries(cargotwin_test_pch PRIVATE Catch2::Catch2)
  cargotwin_flags(cargotwin_test_pch)
  target_precompile_headers(cargotwin_test_pch PRIVATE ${CARGOTWIN_PCH_HEADERS} <catch2/catch.hpp>)
endif()

# one test executable per source folder, mirroring it: tests/<folder>/*_test.cpp -> test_<folder>
foreach(folder sim robot hold render scenarios serve wire wenv qaksys qakenv)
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

# the robot's physics against closed forms (docs/FIDELITY.md, written by the same program in full):
# the bench's short version exits 1 when a figure leaves its tolerance (enabled in session 7 with the
# model fixes of issue 17, every tolerance as it was)
add_test(NAME bench/fidelity-check COMMAND fidelity_bench --check)
set_tests_properties(bench/fidelity-check PROPERTIES TIMEOUT 300)

# the MuJoCo peer (bench/twin_bench.cpp): the default day recorded once, replayed bare and in MuJoCo,
# and every moverobot leg and every take and release of the clamp replayed in MuJoCo from Bullet's
# state at its start, and a take held across the IOPort bed's edge; fails when MuJoCo refuses the
# model or diverges, the replay leaves the twin's trajectory, or a leg, a stroke or the held take
# ends outside the bound the bench states (skipped, exit 77, when built without MuJoCo; a failure then if CI is set)
add_test(NAME bench/twin-peer COMMAND twin_bench --check WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
set_tests_properties(bench/twin-peer PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)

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
# a course-style client written from docs/QAK-WIRE.md alone (not with the server): every reply string
if(CARGOTWIN_PYTHON3)
  add_test(NAME wire/course-client-demo COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/wire/course_client.py
                                                --launch $<TARGET_FILE:wire_basicrobot_demo> --port 0 --seconds 100)
  set_tests_properties(wire/course-client-demo PROPERTIES TIMEOUT 120)
endif()
if(TARGET test_wire)
  add_dependencies(test_wire wire_basicrobot_demo)
endif()

# the reference external system (cargotwin qak-system) over the wire only, against the timed fake
# basicrobot24 and Python fakes of the productservice and the devices: with the built-in names,
# renamed through a profile, and renamed with its events over a real mosquitto (tests/qaksys/qaksys_e2e.py)
add_executable(mqtt_peer qaksys/mqtt_peer.cpp)
target_link_libraries(mqtt_peer PRIVATE cargotwin::wire)
cargotwin_target_options(mqtt_peer)
find_program(CARGOTWIN_MOSQUITTO mosquitto PATHS /usr/sbin /usr/local/sbin)
set(qaksys_e2e ${PROJECT_SOURCE_DIR}/tests/qaksys/qaksys_e2e.py $<TARGET_FILE:cargotwin> $<TARGET_FILE:wire_basicrobot_demo>)
set(qaksys_renamed --profile ${PROJECT_SOURCE_DIR}/scenarios/profiles/renamed.json)
foreach(t default renamed mqtt)
  set(extra "")
  if(t STREQUAL "renamed")
    set(extra ${qaksys_renamed})
  elseif(t STREQUAL "mqtt")
    set(extra ${qaksys_renamed} --mqtt-peer $<TARGET_FILE:mqtt_peer>)
  endif()
  if(CARGOTWIN_PYTHON3 AND (CARGOTWIN_MOSQUITTO OR NOT t STREQUAL "mqtt"))
    add_test(NAME qaksys/e2e-${t} COMMAND ${CARGOTWIN_PYTHON3} ${qaksys_e2e} ${extra})
  else()
    # a skip on a developer's machine, a failure in CI (env CI set)
    add_test(NAME qaksys/e2e-${t} COMMAND sh -c "echo 'qaksys/e2e-${t}: python3 or mosquitto not found (scripts/setup.sh --tests installs them)'; [ -n \"$CI\" ] && exit 1; exit 77")
    set_tests_properties(qaksys/e2e-${t} PROPERTIES SKIP_RETURN_CODE 77)
  endif()
  set_tests_properties(qaksys/e2e-${t} PROPERTIES TIMEOUT 180)
endforeach()
# catalog scenarios with the reference external system (cargotwin qak-system) as the system under
# test over TCP, the twin as its environment (tests/qaksys/over_wire.py): the verdict must be the
# in-process one (every expectation holds). Only scenarios whose timeline and expectations use what
# crosses the wire (docs/QAK-SYSTEM.md says which and why)
foreach(qscen reject-unknown-product reject-productservice-unavailable mongodb-products)
  if(CARGOTWIN_PYTHON3)
    add_test(NAME qak/catalog-${qscen} COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/qaksys/over_wire.py $<TARGET_FILE:cargotwin>
                                               ${PROJECT_SOURCE_DIR}/scenarios/catalog/${qscen}.json ${CMAKE_CURRENT_BINARY_DIR}/qak-${qscen} --timeout 300)
  else()
    add_test(NAME qak/catalog-${qscen} COMMAND sh -c "echo 'python3 not found (scripts/setup.sh --tests installs it)'; [ -n \"$CI\" ] && exit 1; exit 77")
    set_tests_properties(qak/catalog-${qscen} PROPERTIES SKIP_RETURN_CODE 77)
  endif()
  set_tests_properties(qak/catalog-${qscen} PROPERTIES TIMEOUT 360)
endforeach()
# the default day (scenarios/catalog/default-day.json, ~200 s simulated) with cargotwin qak-system as
# the system under test over TCP, paced at 1x (qak-system's timers run on the wall clock: at 2x its
# 5 s product timeout and 3 s container wait would last twice as long in the hold's time):
# the in-process verdict (every expectation), the largest lag printed, and the report's pacing
# warning present exactly when the lag is over 50 ms. COST: ctest -j starts it first, so the other
# tests run beside it instead of after it
if(CARGOTWIN_PYTHON3)
  add_test(NAME qak/default-day COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/qaksys/over_wire.py $<TARGET_FILE:cargotwin>
                                        ${PROJECT_SOURCE_DIR}/scenarios/catalog/default-day.json ${CMAKE_CURRENT_BINARY_DIR}/qak-default-day
                                        --timeout 400 --check-pacing)
else()
  add_test(NAME qak/default-day COMMAND sh -c "echo 'python3 not found (scripts/setup.sh --tests installs it)'; [ -n \"$CI\" ] && exit 1; exit 77")
  set_tests_properties(qak/default-day PROPERTIES SKIP_RETURN_CODE 77)
endif()
set_tests_properties(qak/default-day PROPERTIES TIMEOUT 480 COST 10000)
# `cargotwin serve --system qak:` with cargotwin qak-system attached, judged through serve's HTTP API
# (tests/serve/qak_serve.py): the requests' outcomes, the final hold, the wire's entries in log.jsonl
if(CARGOTWIN_PYTHON3)
  add_test(NAME serve/qak-system COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/serve/qak_serve.py $<TARGET_FILE:cargotwin>
                                         ${PROJECT_SOURCE_DIR}/tests/serve/data/qak-one-load.json ${CMAKE_CURRENT_BINARY_DIR}/serve-qak --timeout 150)
else()
  add_test(NAME serve/qak-system COMMAND sh -c "echo 'python3 not found (scripts/setup.sh --tests installs it)'; [ -n \"$CI\" ] && exit 1; exit 77")
  set_tests_properties(serve/qak-system PROPERTIES SKIP_RETURN_CODE 77)
endif()
set_tests_properties(serve/qak-system PROPERTIES TIMEOUT 240)
# serve shows the same with the built-in cargo logic in process and loaded as a cargo-level library
# (--system libcargo.so): the message log and the final hold, through serve's HTTP API (issue 14)
if(CARGOTWIN_PYTHON3)
  add_test(NAME serve/library-same COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/serve/library_same.py $<TARGET_FILE:cargotwin>
                                           $<TARGET_FILE:cargo> ${PROJECT_SOURCE_DIR}/scenarios/catalog/queue-order.json
                                           ${CMAKE_CURRENT_BINARY_DIR}/serve-library-same --timeout 150)
else()
  add_test(NAME serve/library-same COMMAND sh -c "echo 'python3 not found (scripts/setup.sh --tests installs it)'; [ -n \"$CI\" ] && exit 1; exit 77")
  set_tests_properties(serve/library-same PROPERTIES SKIP_RETURN_CODE 77)
endif()
set_tests_properties(serve/library-same PROPERTIES TIMEOUT 200)
# the same through the renamed profile on both sides (qak-system --profile renamed.json, the twin
# with a copy of it whose declared context is on a free port and is probed), over TCP only; and
# with the events over a real mosquitto started by the test (over_wire.py --mosquitto)
set(qak_renamed ${PROJECT_SOURCE_DIR}/scenarios/profiles/renamed.json)
foreach(qcase renamed-reject-unknown-product renamed-mongodb-products mqtt-reject-productservice-unavailable mqtt-mongodb-products)
  string(REGEX REPLACE "^(renamed|mqtt)-" "" qscen ${qcase})
  set(qextra --profile ${qak_renamed})
  if(qcase MATCHES "^mqtt-")
    list(APPEND qextra --mosquitto)
  endif()
  if(CARGOTWIN_PYTHON3 AND (CARGOTWIN_MOSQUITTO OR NOT qcase MATCHES "^mqtt-"))
    add_test(NAME qak/catalog-${qcase} COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/qaksys/over_wire.py $<TARGET_FILE:cargotwin>
                                               ${PROJECT_SOURCE_DIR}/scenarios/catalog/${qscen}.json ${CMAKE_CURRENT_BINARY_DIR}/qak-${qcase} ${qextra} --timeout 300)
    set_tests_properties(qak/catalog-${qcase} PROPERTIES SKIP_RETURN_CODE 77)
  else()
    add_test(NAME qak/catalog-${qcase} COMMAND sh -c "echo 'python3 or mosquitto not found (scripts/setup.sh --tests installs them)'; [ -n \"$CI\" ] && exit 1; exit 77")
    set_tests_properties(qak/catalog-${qcase} PROPERTIES SKIP_RETURN_CODE 77)
  endif()
  set_tests_properties(qak/catalog-${qcase} PROPERTIES TIMEOUT 360)
endforeach()
# the course-style client (written from the wire's description alone) against the twin's own
# basicrobot24 context driving the physical robot, no system attached
if(CARGOTWIN_PYTHON3)
  add_test(NAME wire/course-client-twin COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/wire/course_client.py
                                                --launch $<TARGET_FILE:cargotwin> run ${PROJECT_SOURCE_DIR}/tests/wire/free-robot.json
                                                --system qak:127.0.0.1:9 --port-basicrobot 0 --port-productservice 0 --port-devices 0
                                                --out ${CMAKE_CURRENT_BINARY_DIR}/course-client-twin)
  set_tests_properties(wire/course-client-twin PROPERTIES TIMEOUT 200)
endif()
# `cargotwin run --system qak:` against a scripted external system (tests/qakenv/qak_peer.py, plain
# sockets on loopback, free ports): one load end to end, and the same under the hostile-wire matrix
foreach(qcase load hostile)
  if(CARGOTWIN_PYTHON3)
    add_test(NAME qakenv/${qcase} COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/qakenv/qak_peer.py $<TARGET_FILE:cargotwin>
                                          ${PROJECT_SOURCE_DIR}/tests/qakenv/one-load.json ${CMAKE_CURRENT_BINARY_DIR}/qakenv-${qcase} ${qcase})
  else()
    add_test(NAME qakenv/${qcase} COMMAND sh -c "echo 'qakenv: python3 not found (scripts/setup.sh installs it)'; [ -n \"$CI\" ] && exit 1; exit 77")
    set_tests_properties(qakenv/${qcase} PROPERTIES SKIP_RETURN_CODE 77)
  endif()
  set_tests_properties(qakenv/${qcase} PROPERTIES TIMEOUT 400)
endforeach()
# the alarm over a real mosquitto (started by the test, loopback): a client of its own (standard
# library MQTT, tests/wire/mqtt_alarm.py, not the twin's code) publishes alarm on the event topic
# mid-plan and must get basicrobot24's moverobotfailed(PLANDONE,PLANTODO) on its TCP connection
if(CARGOTWIN_PYTHON3 AND CARGOTWIN_MOSQUITTO)
  add_test(NAME wire/mqtt-alarm COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/wire/mqtt_alarm.py $<TARGET_FILE:cargotwin>
                                        ${PROJECT_SOURCE_DIR}/tests/wire/free-robot.json ${CMAKE_CURRENT_BINARY_DIR}/wire-mqtt-alarm)
else()
  add_test(NAME wire/mqtt-alarm COMMAND sh -c "echo 'wire/mqtt-alarm: python3 or mosquitto not found (scripts/setup.sh --tests installs them)'; [ -n \"$CI\" ] && exit 1; exit 77")
endif()
set_tests_properties(wire/mqtt-alarm PROPERTIES TIMEOUT 200 SKIP_RETURN_CODE 77)
# a sonar fault judged by timeline marks (robot_halts after f1's start until its end:
# tests/qaksys/sonar-fault-marks.json), the same verdict in process and over the wire: with the
# reference system's own sonar watcher (its sonar_error never crosses the wire), with the twin
# standing in for the watcher (profile sonar_watcher.by = twin, renamed names) over TCP, and the
# same with the events over a real mosquitto (the twin's sonar_fault events and qak-system's alarm
# travel through the broker)
add_test(NAME qak/sonar-fault-marks-inprocess COMMAND cargotwin run ${PROJECT_SOURCE_DIR}/tests/qaksys/sonar-fault-marks.json
                                                  --out ${CMAKE_CURRENT_BINARY_DIR}/qak-sonar-fault-marks-inprocess --quiet)
foreach(qcase sonar-fault-marks sonar-fault-standin sonar-fault-standin-mqtt)
  set(qextra "")
  if(qcase MATCHES "standin")
    set(qextra --profile ${qak_renamed} --sonar-by-twin)
  endif()
  if(qcase MATCHES "mqtt")
    list(APPEND qextra --mosquitto)
  endif()
  if(CARGOTWIN_PYTHON3 AND (CARGOTWIN_MOSQUITTO OR NOT qcase MATCHES "mqtt"))
    add_test(NAME qak/${qcase} COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/qaksys/over_wire.py $<TARGET_FILE:cargotwin>
                                       ${PROJECT_SOURCE_DIR}/tests/qaksys/sonar-fault-marks.json ${CMAKE_CURRENT_BINARY_DIR}/qak-${qcase} ${qextra} --timeout 200)
  else()
    add_test(NAME qak/${qcase} COMMAND sh -c "echo 'python3 or mosquitto not found (scripts/setup.sh --tests installs them)'; [ -n \"$CI\" ] && exit 1; exit 77")
  endif()
  set_tests_properties(qak/${qcase} PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
endforeach()
# `cargotwin serve --system qak: --profile` (and with --mqtt over a real mosquitto) with qak-system
# speaking the renamed profile, judged through serve's HTTP API
foreach(scase renamed renamed-mqtt)
  set(sextra --profile ${qak_renamed})
  if(scase MATCHES "mqtt")
    list(APPEND sextra --mosquitto)
  endif()
  if(CARGOTWIN_PYTHON3 AND (CARGOTWIN_MOSQUITTO OR NOT scase MATCHES "mqtt"))
    add_test(NAME serve/qak-${scase} COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/serve/qak_serve.py $<TARGET_FILE:cargotwin>
                                             ${PROJECT_SOURCE_DIR}/tests/serve/data/qak-one-load.json ${CMAKE_CURRENT_BINARY_DIR}/serve-qak-${scase} ${sextra} --timeout 150)
  else()
    add_test(NAME serve/qak-${scase} COMMAND sh -c "echo 'python3 or mosquitto not found (scripts/setup.sh --tests installs them)'; [ -n \"$CI\" ] && exit 1; exit 77")
  endif()
  set_tests_properties(serve/qak-${scase} PROPERTIES TIMEOUT 240 SKIP_RETURN_CODE 77)
endforeach()
# "handling": "commanded": a scripted system that works the clamp itself over the wire (gripper
# requests on the basicrobot context, tests/qakenv/commanded_peer.py), and a container_stored trigger
if(CARGOTWIN_PYTHON3)
  add_test(NAME qakenv/commanded COMMAND ${CARGOTWIN_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/qakenv/commanded_peer.py $<TARGET_FILE:cargotwin>
                                         ${PROJECT_SOURCE_DIR}/tests/qakenv/one-load-commanded.json ${CMAKE_CURRENT_BINARY_DIR}/qakenv-commanded)
else()
  add_test(NAME qakenv/commanded COMMAND sh -c "echo 'qakenv: python3 not found (scripts/setup.sh installs it)'; [ -n \"$CI\" ] && exit 1; exit 77")
  set_tests_properties(qakenv/commanded PROPERTIES SKIP_RETURN_CODE 77)
endif()
set_tests_properties(qakenv/commanded PROPERTIES TIMEOUT 300)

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
set_tests_properties(serve/soak PROPERTIES TIMEOUT 400)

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

# A clean checkout has no timing history (Testing/Temporary/CTestCostData.txt), so ctest -j2 would start
# the tests in the order they are declared and leave the long, mostly waiting ones (paced to the wall
# clock) for the end, one beside the other. Their costs (seconds, measured on a quiet 2-core machine)
# start them first, beside the short CPU-bound ones.
foreach(tc serve/soak:122 qak/catalog-reject-productservice-unavailable:59 qak/catalog-mongodb-products:49
           qakenv/load:44 qakenv/hostile:44 catalog-as-library:30 wenv/client-loaded:26 qaksys/e2e-mqtt:21
           qaksys/e2e-renamed:21 qaksys/e2e-default:21 serve/e2e-browser:18 catalog-golden-hashes:15
           wenv/client-plan:13 wire/course-client-twin:11 serve/qak-system:55 qakenv/commanded:49
           qak/catalog-mqtt-reject-productservice-unavailable:65 qak/catalog-renamed-mongodb-products:52
           qak/catalog-mqtt-mongodb-products:50 qak/sonar-fault-marks:56 qak/sonar-fault-standin:56
           qak/sonar-fault-standin-mqtt:55 serve/qak-renamed:53 serve/qak-renamed-mqtt:53 wire/mqtt-alarm:10)
  string(REPLACE ":" ";" tc ${tc})
  list(GET tc 0 tname)
  list(GET tc 1 tcost)
  if(TEST ${tname})
    set_tests_properties(${tname} PROPERTIES COST ${tcost})
  endif()
endforeach()
