#!/usr/bin/env bash
# installs the Debian packages cargotwin needs (idempotent; run as root, or with sudo, on Debian 12).
#
#   scripts/setup.sh           what the main job needs: configure, build the `cargotwin` target, run
#                              scenarios, render pictures and encode videos (the README's first command)
#   scripts/setup.sh --tests   that and what the tests and benchmarks need on top: Chromium, Node.js and
#                              playwright-core (the browser test of the live view), clang (the sanitizer
#                              build and the fuzz targets), MuJoCo and valgrind (bench/)
#
# The split is there because the test-only packages are most of the download and install time of a
# fresh machine (Chromium, clang and LLVM alone are several hundred MB) and the main job uses none of them.
set -euo pipefail
TESTS=0
for a in "$@"; do
  case $a in
    --tests) TESTS=1 ;;
    -h | --help) sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "scripts/setup.sh: unknown option '$a' (allowed: --tests, --help)" >&2; exit 2 ;;
  esac
done
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
# the main job. Everything `cmake -S . -B build` requires to configure is here, the test framework
# included (catch2: headers only, small), so that the same build folder later serves the tests too;
# cpp-httplib (headers only) is for `cargotwin serve`, which is part of the cargotwin program;
# libmosquitto-dev is the MQTT client of the QAK wire (wire/mqtt.hpp, part of the cargotwin program);
# libav*-dev: the headers of the in-process video encoder (render/detail/libav_encoder.hpp), whose
# libraries ffmpeg brings.
$SUDO apt-get install -y --no-install-recommends \
  build-essential cmake pkg-config \
  libbullet-dev libeigen3-dev libosmesa6-dev \
  nlohmann-json3-dev catch2 libcli11-dev libstb-dev libpng-dev libcpp-httplib-dev libboost-dev libmosquitto-dev \
  ffmpeg libavcodec-dev libavformat-dev libavutil-dev fonts-dejavu-core ca-certificates
[[ $TESTS == 1 ]] || exit 0

# the browser test of `cargotwin serve`: Debian's chromium, and playwright-core at the version of
# package-lock.json (npm ci: node_modules/ in the repository's root; 1.61, the last that runs on
# Debian 12's Node.js 18)
$SUDO apt-get install -y --no-install-recommends chromium
# Node.js and npm: Debian's, only where there is no npm yet (a machine with NodeSource's Node.js has
# npm inside its nodejs package, which Debian's npm package would conflict with)
command -v npm > /dev/null || $SUDO apt-get install -y --no-install-recommends nodejs npm
(cd "$(dirname "$0")/.." && npm ci --no-audit --no-fund)
# the sanitizer build and the fuzz targets (scripts/sanitize.sh): clang, its runtimes (libFuzzer,
# ASan, UBSan) and llvm-symbolizer for readable reports
$SUDO apt-get install -y --no-install-recommends clang-14 libclang-rt-14-dev llvm-14
# the QAK wire's second, independent client (tests/wire/basicrobot_client.py): python3, standard library only
$SUDO apt-get install -y --no-install-recommends python3
# the MQTT tests (tests/wire/mqtt_test.cpp, qaksys/e2e-mqtt) start a real broker: Debian's mosquitto
$SUDO apt-get install -y --no-install-recommends mosquitto
# for the benchmarks: MuJoCo, the peer engine of bench/twin_bench, and valgrind (callgrind) for
# bench/run.sh
$SUDO apt-get install -y --no-install-recommends libmujoco-dev valgrind
