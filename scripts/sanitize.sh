#!/usr/bin/env bash
# hostile input and runtime faults, as CI runs them: a clang build with AddressSanitizer and
# UndefinedBehaviorSanitizer (build-asan/, only the tests, the command and the fuzz targets); the
# unit tests and a few scenarios under the sanitizers; then each fuzz target for FUZZ_SECONDS
# (default 60), two at a time.
# usage: scripts/sanitize.sh            (after scripts/setup.sh --tests; from anywhere)
set -euo pipefail
cd "$(dirname "$0")/.."
build=build-asan
fuzz_seconds="${FUZZ_SECONDS:-60}"
# -O1 and line tables: what the sanitizers' own documentation recommends (readable reports, a quicker build)
CC=clang-14 CXX=clang++-14 cmake -S . -B "$build" -DCARGOTWIN_SANITIZE=ON -DCARGOTWIN_FUZZ=ON -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_CXX_FLAGS_RELEASE="-O1 -gline-tables-only -DNDEBUG" -DCMAKE_C_FLAGS_RELEASE="-O1 -gline-tables-only -DNDEBUG" > /dev/null
cmake --build "$build" -j2 --target cargotwin test_sim test_robot test_hold test_scenarios test_render \
  test_plugin_controller test_nan_controller test_wire wire_basicrobot_demo fuzz_scenario fuzz_layout fuzz_products fuzz_payload fuzz_qakline
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1"
export LSAN_OPTIONS="suppressions=$PWD/tests/fuzz/lsan.supp"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export ASAN_SYMBOLIZER_PATH=/usr/lib/llvm-14/bin/llvm-symbolizer
# runs make their videos with the ffmpeg program here: in a process that has dlopened libOSMesa
# (and LLVM) and then libavcodec's ~130 libraries, clang 14's LeakSanitizer reads a garbage entry of
# glibc's dynamic TLS vector at exit ("DTLS 8 at 0x1e87-...") and its tracer crashes (signal 11).
# The in-process encoder itself is still tested under the sanitizers by test_render, which asks for
# it explicitly.
export CARGOTWIN_VIDEO_ENCODER=program
# the unit tests (every Catch2 test) and a few scenarios of the catalog; not the batch test, whose
# wall-clock limit per run the sanitizers' slowdown can exceed
ctest --test-dir "$build" --output-on-failure -j2 \
  -R '^(sim|robot|hold|render|scenarios|wire)/|^catalog/(default-day|sonar-fault-while-carrying|mongodb-products|faults/motor-stall-carrying)$' \
  -E 'batch: runs in parallel'
# the fuzz targets, two at a time
scripts/fuzz.sh "$build" "$fuzz_seconds" scenario layout &
a=$!
scripts/fuzz.sh "$build" "$fuzz_seconds" products payload qakline &
b=$!
status=0
wait $a || status=1
wait $b || status=1
exit $status
