#!/usr/bin/env bash
# bench/run.sh: every benchmark of issue 7, measured on this machine and written into BENCH.md at the
# repository's root (the file is rewritten entirely; no figure in it is typed by hand).
#
#   (a) real-time factor of the default day headless and of the whole catalog in `batch`
#   (b) the twin's overhead over the bare world (twin_bench: the same commands replayed)
#   (c) the peer: the same robot in MuJoCo, the same commands (twin_bench)
#   (d) rendering frames/s and the real-time factor with --video (render_bench)
#   (e) batch scaling: the catalog with -j1 and -j2
#   (f) peak memory of a headless run and of a video run (/usr/bin/time)
#   and the instruction counts of the default day under callgrind (repeatable on a loaded machine).
#   It also rewrites docs/FIDELITY.md (fidelity_bench: the robot's physics against closed forms)
#   and docs/PEER.md (twin_bench: the MuJoCo peer leg by leg, simulated figures only).
#
# usage: bench/run.sh [--quick]     (--quick: one repeat of everything, no callgrind: checks the script)
# env:   BUILD=build  REPEATS=9  BATCH_REPEATS=5  VIDEO_REPEATS=3  CALLGRIND=1  KEEP_TMP=
# needs: a configured build folder (cmake -S . -B build), /usr/bin/time, awk; valgrind for callgrind.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
BUILD=${BUILD:-build}
REPEATS=${REPEATS:-9}
BATCH_REPEATS=${BATCH_REPEATS:-5}
VIDEO_REPEATS=${VIDEO_REPEATS:-3}
CALLGRIND=${CALLGRIND:-1}
if [[ ${1:-} == "--quick" ]]; then REPEATS=1; BATCH_REPEATS=1; VIDEO_REPEATS=1; CALLGRIND=0; fi
OUT=$ROOT/BENCH.md
TMP=$(mktemp -d /tmp/cargotwin-bench.XXXXXX)
[[ -n ${KEEP_TMP:-} ]] || trap 'rm -rf "$TMP"' EXIT   # KEEP_TMP=1 keeps the raw measurements

log() { echo "bench: $*" >&2; }

log "building (cargotwin, twin_bench, render_bench, fidelity_bench) in $BUILD"
[[ -f $BUILD/CMakeCache.txt ]] || cmake -S . -B "$BUILD" >&2
cmake --build "$BUILD" -j"$(nproc)" --target cargotwin twin_bench render_bench fidelity_bench >&2
CT=$BUILD/cargotwin

# median, min and max of the numbers on stdin, printed as "median | min | max" with format $1
stats() {
  sort -g | awk -v f="$1" '{ v[NR] = $1 } END {
    if (NR == 0) { print "n/a | n/a | n/a"; exit }
    m = (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2
    printf(f " | " f " | " f "\n", m, v[1], v[NR]) }'
}
median() { sort -g | awk '{ v[NR] = $1 } END { if (NR == 0) print "nan"; else print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
now() { date +%s.%N; }
# the first number after "KEY": in a JSON file, or the sum of every such number
json_num() { grep -o "\"$1\": *[-0-9.e+]*" "$2" | sed -n '1,1p' | sed 's/.*: *//'; }
json_sum() { grep -o "\"$1\": *[-0-9.e+]*" "$2" | sed 's/.*: *//' | awk '{ s += $1 } END { print s + 0 }'; }

LOAD_START=$(cut -d' ' -f1-3 /proc/loadavg)
# the section bench/fork_bench.sh writes is kept as it is (it is measured by that script)
FORK_SECTION=$(awk '/<!-- fork-bench:start -->/,/<!-- fork-bench:end -->/' "$OUT" 2>/dev/null || true)
DATE=$(date -u '+%Y-%m-%d %H:%M UTC')

# a timed run of the cargotwin command: appends "wall_s sim_s peak_kb cpu_s" to file $1 (cpu: user + system)
timed_run() {
  local file=$1; shift
  local t0 t1
  t0=$(now)
  /usr/bin/time -f '%M %U %S' -o "$TMP/rss" "$CT" "$@" >/dev/null 2>"$TMP/stderr" || { cat "$TMP/stderr" >&2; log "FAILED: cargotwin $*"; }
  t1=$(now)
  local dir
  dir=$(printf '%s\n' "$@" | awk 'p { print; exit } $0 == "--out" { p = 1 }')
  echo "$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }') $(json_num sim_time_s "$dir/report.json") $(tail -1 "$TMP/rss" | awk '{ print $1, $2 + $3 }')" >>"$file"
}

# (a, f) the default day headless, and with --video
log "the default day headless, $REPEATS runs"
for i in $(seq "$REPEATS"); do timed_run "$TMP/day" run --quiet --out "$TMP/day-out"; done
log "the default day with --video, $VIDEO_REPEATS runs"
for i in $(seq "$VIDEO_REPEATS"); do timed_run "$TMP/video" run --video --quiet --out "$TMP/video-out"; done

# (a, e) the catalog in batch, -j1 and -j2 alternately (so that a change of load hits both)
NCAT=$(find scenarios/catalog -name '*.json' | wc -l)
log "the catalog ($NCAT scenarios) in batch, -j1 and -j2, $BATCH_REPEATS runs each"
for i in $(seq "$BATCH_REPEATS"); do
  for j in 1 2; do
    rm -rf "$TMP/batch"
    t0=$(now)
    /usr/bin/time -f '%U %S' -o "$TMP/cpu" "$CT" batch scenarios/catalog -j$j --out "$TMP/batch" >"$TMP/batch.log" 2>&1 ||
      log "batch -j$j: some runs failed (see below)"
    t1=$(now)
    passed=$(grep -c '"passed": true' "$TMP/batch/summary.json" || true)
    echo "$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }') $(json_sum sim_time_s "$TMP/batch/summary.json") $passed $(tail -1 "$TMP/cpu" | awk '{ print $1 + $2 }')" >>"$TMP/batch-j$j"
  done
done

# (b, c) twin vs bare world, and the MuJoCo peer
log "twin_bench ($REPEATS repeats)"
# (the leg-by-leg comparison depends on simulated time only: it rewrites docs/PEER.md)
"$BUILD/twin_bench" "$REPEATS" "$BUILD/twin_bench_hold.xml" "$BUILD/twin_bench_poses.csv" docs/PEER.md >"$TMP/twin.md" ||
  log "twin_bench: a check failed (see BENCH.md's section b, c)"

# (d) rendering
log "render_bench ($VIDEO_REPEATS repeats, frames only: the runs with video are measured above)"
"$BUILD/render_bench" "$VIDEO_REPEATS" 100 0 >"$TMP/render.txt"

# the robot's physics against closed forms: docs/FIDELITY.md (simulated time only: the load does not change it)
log "fidelity_bench (docs/FIDELITY.md)"
FIDELITY_VERDICT="every figure within its tolerance"
"$BUILD/fidelity_bench" --out docs/FIDELITY.md >"$TMP/fidelity.md" || FIDELITY_VERDICT="some figures outside their tolerance"
FIDELITY_FAILS=$(grep -c '\*\*FAIL\*\*' "$TMP/fidelity.md" || true)

# instruction counts (callgrind): the default day headless
CG=""
if [[ $CALLGRIND == 1 ]] && command -v valgrind >/dev/null; then
  log "callgrind of the default day (slow: about a minute per simulated minute)"
  valgrind --tool=callgrind --callgrind-out-file="$TMP/cg.out" "$CT" run --quiet --out "$TMP/cg-out" >/dev/null 2>"$TMP/cg.log" || true
  CG=$TMP/cg.out
fi

LOAD_END=$(cut -d' ' -f1-3 /proc/loadavg)

# the figures the targets are judged on
col() { awk -v c="$1" '{ print $c }' "$2"; }
DAY_WALL=$(col 1 "$TMP/day" | median | awk '{ printf("%.3f", $1) }')
DAY_CPU=$(col 4 "$TMP/day" | median | awk '{ printf("%.3f", $1) }')
# the speed-up as the median of the pairs' ratios: -j1 and -j2 runs alternate, so each pair shares
# the machine's state (its speed drifts by tens of percent over minutes); the ratio of the two
# medians, which mixes runs minutes apart, is shown beside it
J1=$(col 1 "$TMP/batch-j1" | median)
J2=$(col 1 "$TMP/batch-j2" | median)
SPEEDUP_OF_MEDIANS=$(awk -v a="$J1" -v b="$J2" 'BEGIN { printf("%.2f", a / b) }')
SPEEDUP=$(paste -d' ' "$TMP/batch-j1" "$TMP/batch-j2" | awk '{ h = NF / 2; print $1 / $(h + 1) }' | median | awk '{ printf("%.2f", $1) }')
VIDEO_WALL=$(col 1 "$TMP/video" | median | awk '{ printf("%.2f", $1) }')
VIDEO_CPU=$(col 4 "$TMP/video" | median | awk '{ printf("%.1f", $1) }')
VIDEO_RTF=$(awk '{ print $2 / $1 }' "$TMP/video" | median | awk '{ printf("%.1f", $1) }')
# render_bench's medians: the first figure after "median" on a row
rb() { grep -F "$1" "$TMP/render.txt" | grep -v -F "$2" | sed -n '1,1p' | awk '{ for (i = 1; i < NF; ++i) if ($i == "median") { print $(i + 1); exit } }'; }
R640=$(rb '640x480 overview ' 'CPU'); R640_CPU=$(rb '640x480 overview, CPU' '@@')
R720=$(rb '1280x720 overview ' 'CPU' | sed -n 1p); R720_CPU=$(rb '1280x720 overview, CPU' '@@')
RPNG=$(rb 'PNG encoding 1280x720 (' 'CPU'); RPNG_CPU=$(rb 'PNG encoding 1280x720, CPU' '@@')
R640_WHOLE=$(rb '640x480 overview, every frame whole' 'CPU'); R720_WHOLE=$(rb '1280x720 overview, every frame whole' 'CPU')
RATIO=$(grep '^| twin wall / bare wall' "$TMP/twin.md" | awk -F'|' '{ gsub(/ /, "", $3); print $3 }' || true)
PEER=$(grep '^| Bullet steps/s / MuJoCo' "$TMP/twin.md" | awk -F'|' '{ gsub(/ /, "", $3); print $3 }' || true)
verdict() { awk -v x="$1" -v lim="$2" -v op="$3" 'BEGIN { if (x == "" || x == "nan") print "not measured"; else if ((op == "<=" && x <= lim) || (op == ">=" && x >= lim) || (op == "<" && x < lim) || (op == ">" && x > lim)) print "**met**"; else print "**not met**" }'; }

{
  echo "# BENCH: cargotwin's benchmarks"
  echo
  echo "Written by \`bench/run.sh\` on $DATE; every figure below was measured by it (median, min and max of"
  echo "several runs). Rerun it to refresh this file: \`bench/run.sh\` (about 5–10 minutes)."
  echo
  echo "## The machine"
  echo
  echo "| | |"
  echo "|---|---|"
  echo "| cores (nproc) | $(nproc) |"
  echo "| CPU | $(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //') |"
  echo "| memory | $(awk '/MemTotal/ { printf("%.1f GiB", $2 / 1048576) }' /proc/meminfo) |"
  echo "| load average (1, 5, 15 min) at the start | $LOAD_START |"
  echo "| load average at the end | $LOAD_END |"
  echo "| OS | $(. /etc/os-release && echo "$PRETTY_NAME") |"
  echo "| compiler | $(c++ --version | sed -n '1,1p') |"
  echo "| build type | $(grep -m1 '^CMAKE_BUILD_TYPE' "$BUILD/CMakeCache.txt" | cut -d= -f2) |"
  echo "| Bullet | $(pkg-config --modversion bullet-float64 2>/dev/null || echo '?') (float64) |"
  echo "| MuJoCo | $(dpkg-query -W -f='${Version}' libmujoco-dev 2>/dev/null || echo 'not installed') |"
  echo "| commit | $(git rev-parse --short HEAD)$(git diff --quiet HEAD -- . ':!BENCH.md' || echo ' (with local changes)') |"
  echo
  echo "A load average above 0 means other programs shared the cores: wall-clock figures are then noisy."
  echo
  echo "## (a, f) The default day: real-time factor, wall time, peak memory"
  echo
  echo "The \`cargotwin\` command as a user runs it (process start to exit, outputs written); peak memory"
  echo "is the maximum resident set size reported by \`/usr/bin/time\` (with --video, the larger of"
  echo "cargotwin's and its ffmpeg child's, as the kernel reports it)."
  echo
  echo "| figure | median | min | max | unit |"
  echo "|---|---|---|---|---|"
  echo "| default day headless (\`run\`), wall | $(col 1 "$TMP/day" | stats %.3f) | s |"
  echo "| default day headless, real-time factor | $(awk '{ print $2 / $1 }' "$TMP/day" | stats %.0f) | x |"
  echo "| default day headless, CPU time (user + system; the figure least affected by other programs) | $(col 4 "$TMP/day" | stats %.3f) | s |"
  echo "| default day headless, peak memory | $(awk '{ print $3 / 1024 }' "$TMP/day" | stats %.1f) | MiB |"
  echo "| default day \`run --video\` (1280x720, 30 fps), wall | $(col 1 "$TMP/video" | stats %.2f) | s |"
  echo "| default day \`run --video\`, real-time factor | $(awk '{ print $2 / $1 }' "$TMP/video" | stats %.1f) | x |"
  echo "| default day \`run --video\`, peak memory | $(awk '{ print $3 / 1024 }' "$TMP/video" | stats %.1f) | MiB |"
  echo
  echo "Simulated time of the default day: $(head -1 "$TMP/day" | awk '{ print $2 }') s (it ends when the hold is idle). Runs: $REPEATS headless, $VIDEO_REPEATS with video."
  echo
  echo "## (a, e) The catalog in batch: real-time factor and scaling"
  echo
  echo "\`cargotwin batch scenarios/catalog -jN\` ($NCAT scenarios; $BATCH_REPEATS runs each, -j1 and -j2 alternating)."
  echo
  echo "| figure | median | min | max | unit |"
  echo "|---|---|---|---|---|"
  for j in 1 2; do
    echo "| catalog -j$j, wall | $(col 1 "$TMP/batch-j$j" | stats %.2f) | s |"
    echo "| catalog -j$j, real-time factor (sum of simulated s / wall s) | $(awk '{ print $2 / $1 }' "$TMP/batch-j$j" | stats %.0f) | x |"
  done
  for j in 1 2; do
    echo "| catalog -j$j, CPU time of the batch and its runs (user + system) | $(col 4 "$TMP/batch-j$j" | stats %.2f) | s |"
    echo "| catalog -j$j, cores the batch had (CPU time / wall) | $(awk '{ print $4 / $1 }' "$TMP/batch-j$j" | stats %.2f) | cores |"
  done
  echo "| speed-up -j2 over -j1 (pairs of runs) | $(paste -d' ' "$TMP/batch-j1" "$TMP/batch-j2" | awk '{ h = NF / 2; print $1 / $(h + 1) }' | stats %.2f) | x |"
  echo
  echo "With other programs running, the batch gets less than one core per job: compare the cores it had with -jN."
  echo
  echo "Scenarios passed per batch run: -j1 $(col 3 "$TMP/batch-j1" | tr '\n' ' ')/ $NCAT; -j2 $(col 3 "$TMP/batch-j2" | tr '\n' ' ')/ $NCAT. Simulated time of the catalog: $(head -1 "$TMP/batch-j1" | awk '{ print $2 }') s."
  echo
  echo "## (b, c) The twin's overhead over the bare world, and the MuJoCo peer"
  echo
  echo "\`build/twin_bench $REPEATS\` (bench/twin_bench.cpp). The bare replay steps the same hold world"
  echo "(HoldWorld::physics_step: motor drives, gripper servo, Bullet) with the commands recorded from"
  echo "the twin before every physics step; no bus, controllers, recorder or invariant monitor. The peer"
  echo "is the same hold in MuJoCo (the robot with its sprung casters, the fixtures, the containers as free"
  echo "bodies, the clamp; bench/mujoco_peer.hpp), written by twin_bench from the same layout and robot"
  echo "parameters and driven by the same recorded wheel and gripper commands through the same drive law:"
  echo "its steps/s are measured on the same day's work as the bare replay's. The model is kept in"
  echo "\`$BUILD/twin_bench_hold.xml\`, both robots' poses, second by second, in \`$BUILD/twin_bench_poses.csv\`;"
  echo "the leg-by-leg comparison (each \`moverobot\` leg from Bullet's state at its start) is in"
  echo "[docs/PEER.md](docs/PEER.md)."
  cat "$TMP/twin.md"
  echo
  echo "## (d) Rendering"
  echo
  echo "\`build/render_bench $VIDEO_REPEATS 100 0\` (bench/render_bench.cpp): frames/s of two consecutive scenes of the default day, drawn in turn"
  echo "(the robot carrying), OSMesa (software rendering), HUD and shadows on. A renderer draws again only the regions that"
  echo "changed since its last frame (the same pixels as drawing it whole: \`render_bench --hashes\`); the rows \"every frame whole\""
  echo "draw each frame in full. The real-time factor with --video is in (a, f) above."
  echo
  echo '```'
  cat "$TMP/render.txt"
  echo '```'
  echo
  echo "## The robot's physics against closed forms"
  echo
  echo "\`build/fidelity_bench --out docs/FIDELITY.md\` (bench/fidelity_bench.cpp) rewrote [docs/FIDELITY.md](docs/FIDELITY.md):"
  echo "$FIDELITY_VERDICT ($FIDELITY_FAILS figures marked FAIL). Its figures are simulated, not timed: the machine's load does not change them."
  echo
  if [[ -n $CG ]]; then
    echo "## Instruction counts (callgrind)"
    echo
    echo "\`valgrind --tool=callgrind build/cargotwin run --quiet\` (the default day headless). Instruction"
    echo "counts do not depend on the machine's load: use them to compare before and after a change."
    echo
    callgrind_annotate --inclusive=yes "$CG" 2>/dev/null >"$TMP/cg.txt" || true
    ir() { grep -m1 -F "$1" "$TMP/cg.txt" | awk '{ gsub(/,/, "", $1); print $1 }' || true; }
    TOTAL=$(grep -m1 'PROGRAM TOTALS' "$TMP/cg.txt" | awk '{ gsub(/,/, "", $1); print $1 }')
    RUN=$(ir 'cargotwin::scenarios::run_scenario(')
    PHYS=$(ir 'cargotwin::hold::HoldWorld::physics_step(')
    BT=$(ir 'btDiscreteDynamicsWorld::stepSimulation(')
    echo "| part | instructions (inclusive) | share |"
    echo "|---|---|---|"
    for kv in "whole process@$TOTAL" "run_scenario (the twin)@$RUN" "HoldWorld::physics_step (the bare world)@$PHYS" "Bullet's stepSimulation@$BT"; do
      echo "| ${kv%%@*} | $(awk -v v="${kv##*@}" 'BEGIN { printf("%.1f M", v / 1e6) }') | $(awk -v v="${kv##*@}" -v t="$TOTAL" 'BEGIN { printf("%.1f%%", 100 * v / t) }') |"
    done
    CG_RATIO=$(awk -v a="$RUN" -v b="$PHYS" 'BEGIN { if (b > 0) printf("%.3f", a / b) }')
    echo
    echo "The twin over the bare world in instructions (run_scenario / physics_step): **$CG_RATIO**."
    echo "The most expensive functions, inclusive:"
    echo
    echo '```'
    grep -E '^ *[0-9,]+ \(' "$TMP/cg.txt" | grep -v -E '\?\?\?:0x|below main|libc-start|^ *[0-9,]+ \([ 0-9.]+%\)  /work/' | sed -n '1,30p' | cut -c1-170
    echo '```'
    echo
  fi
  echo "## The targets"
  echo
  echo "| target | measured (median) | verdict |"
  echo "|---|---|---|"
  echo "| twin's overhead over the bare world at most 10% | twin/bare = $RATIO | $(verdict "$RATIO" 1.10 '<=') |"
  if [[ -n ${CG_RATIO:-} ]]; then echo "| the same, in instructions (callgrind) | twin/bare = $CG_RATIO | $(verdict "$CG_RATIO" 1.10 '<=') |"; fi
  echo "| faster than MuJoCo on the equivalent world | Bullet/MuJoCo steps/s = $PEER | $(verdict "$PEER" 1.0 '>') |"
  echo "| -j2 at least 1.8x faster than -j1 | $SPEEDUP x (median of the pairs; ratio of the medians $SPEEDUP_OF_MEDIANS x) | $(verdict "$SPEEDUP" 1.8 '>=') |"
  echo "| the default day headless under 1 s of wall time | wall $DAY_WALL s (CPU $DAY_CPU s) | $(verdict "$DAY_WALL" 1.0 '<') |"
  echo "| \`run --video\` of the default day at least 6x real time (1280x720, 30 fps; 2.8x on 2026-12-15, commit 8e62f13) | ${VIDEO_RTF}x (wall $VIDEO_WALL s, CPU of cargotwin and ffmpeg $VIDEO_CPU s) | $(verdict "$VIDEO_RTF" 6 '>=') |"
  echo "| rendering at least 500 frames/s at 640x480 (overview, HUD and shadows on; consecutive frames, as the video draws them) | $R640 frames/s (CPU $R640_CPU ms a frame; every frame drawn whole: $R640_WHOLE frames/s) | $(verdict "$R640" 500 '>=') |"
  echo "| rendering at least 200 frames/s at 1280x720 | $R720 frames/s (CPU $R720_CPU ms a frame; every frame drawn whole: $R720_WHOLE frames/s) | $(verdict "$R720" 200 '>=') |"
  echo "| PNG snapshots at least 60 images/s at 1280x720 | $RPNG images/s (CPU $RPNG_CPU ms an image) | $(verdict "$RPNG" 60 '>=') |"
  echo
  echo "Wall-clock targets are judged on the median wall time, which other programs on the machine slow down (see the load"
  echo "above); the CPU figures beside them are what the work itself costs."
} >"$OUT"
if [[ -n $FORK_SECTION ]]; then printf '\n%s\n' "$FORK_SECTION" >>"$OUT"; fi
log "wrote $OUT (load average at the start $LOAD_START, at the end $LOAD_END)"
