#!/usr/bin/env bash
# installs every Debian package cargotwin needs to build, test, render and encode video.
# usage: sudo scripts/setup.sh   (idempotent; run as root on Debian 12)
set -euo pipefail
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
$SUDO apt-get install -y --no-install-recommends \
  build-essential cmake pkg-config \
  libbullet-dev libeigen3-dev libosmesa6-dev \
  nlohmann-json3-dev catch2 libcli11-dev libstb-dev \
  ffmpeg fonts-dejavu-core

# `cargotwin serve` and its browser test: cpp-httplib, Debian's chromium, and playwright-core at the
# version of package-lock.json (npm ci: node_modules/ in the repository's root; 1.61, the last that runs
# on Debian 12's Node.js 18)
$SUDO apt-get install -y --no-install-recommends libcpp-httplib-dev chromium ca-certificates
# the WEnv endpoint (wenv/): Boost.Beast for its WebSocket side (header-only, in libboost-dev; its HTTP
# side is cpp-httplib, above); its test client is the npm package ws (package-lock.json, npm ci below)
$SUDO apt-get install -y --no-install-recommends libboost-dev
# Node.js and npm: Debian's, only where there is no npm yet (a machine with NodeSource's Node.js has
# npm inside its nodejs package, which Debian's npm package would conflict with)
command -v npm > /dev/null || $SUDO apt-get install -y --no-install-recommends nodejs npm
(cd "$(dirname "$0")/.." && npm ci --no-audit --no-fund)
# the sanitizer build and the fuzz targets (scripts/sanitize.sh): clang, its runtimes (libFuzzer,
# ASan, UBSan) and llvm-symbolizer for readable reports
$SUDO apt-get install -y --no-install-recommends clang-14 libclang-rt-14-dev llvm-14
# the QAK wire's second, independent client (tests/wire/basicrobot_client.py): python3, standard library only
$SUDO apt-get install -y --no-install-recommends python3
# for the benchmarks only: MuJoCo, the peer engine of bench/twin_bench, and valgrind (callgrind) for bench/run.sh
$SUDO apt-get install -y --no-install-recommends libmujoco-dev valgrind
