#!/usr/bin/env bash
# bench/fork_bench.sh: the figures of issue 19 (checkpoint and fork), measured on this machine in one
# run and written into BENCH.md's section "Forked sweeps" (that section is replaced, or appended;
# the rest of the file is left as it is; bench/run.sh keeps the section when it rewrites the file).
#
# The sweep: the default day with one more action, a motor fault of the left wheel (torque 20 % for
# 5 s) whose start is varied over 130-190 s, the last third of the day; RUNS variants, one seed
# (--same-seed), -jJOBS; once from scratch (--no-fork) and once forked (--fork), one after the other.
# Figures: wall time of the whole sweep, CPU time, peak memory of the whole process tree (the sweep
# and its children, sampled every 0.1 s: the sum of RSS, which counts a page shared copy-on-write
# by the base and its children once per process, and the sum of PSS, which shares it out), the
# verdicts of both (they must be identical), and the events.jsonl of every variant compared.
#
# usage: bench/fork_bench.sh          env: BUILD=build RUNS=200 JOBS=2 REPEATS=3
# needs: a built $BUILD/cargotwin, node (to write the scenario), jq, /usr/bin/time, python3.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
RUNS=${RUNS:-200}
JOBS=${JOBS:-2}
REPEATS=${REPEATS:-3}
CT=$BUILD/cargotwin
OUT=BENCH.md
TMP=$(mktemp -d /tmp/cargotwin-forkbench.XXXXXX)
[[ -n ${KEEP_TMP:-} ]] || trap 'rm -rf "$TMP"' EXIT
log() { echo "fork_bench: $*" >&2; }
[[ -x $CT ]] || { log "no $CT: build it first (cmake --build $BUILD --target cargotwin)"; exit 2; }

# the scenario: the default day and the late fault (timeline index 13)
node -e '
  const fs = require("fs");
  const d = JSON.parse(fs.readFileSync("scenarios/catalog/default-day.json", "utf8"));
  d.name = "late-fault-day";
  d.description = "The default day with a motor fault of the left wheel late in the day (bench/fork_bench.sh). " + d.description;
  d.timeline.push({ id: "late-fault", at: 160, do: "motor_fault", wheel: "left", torque_scale: 0.2, duration_s: 5 });
  fs.writeFileSync(process.argv[1], JSON.stringify(d, null, 2) + "\n");
' "$TMP/late-fault-day.json"
FAULT_INDEX=$(jq '.timeline | length - 1' "$TMP/late-fault-day.json")
VARY="/timeline/$FAULT_INDEX/at=130:190"

# the peak memory of a process tree, sampled every 0.1 s by one process reading /proc (the sum of
# RSS, which counts a page shared copy-on-write by the base and its children once per process, and
# the sum of PSS, which shares it out): "peak_rss_kib peak_pss_kib" into $2 when the root has gone.
# (A shell loop starting ps and awk for every sample took ~20 % of the machine from the sweep.)
SAMPLER='
import os, sys, time
root, out = int(sys.argv[1]), sys.argv[2]
def kids(pid):
    try:
        return [int(c) for t in os.listdir(f"/proc/{pid}/task") for c in open(f"/proc/{pid}/task/{t}/children").read().split()]
    except OSError:
        return []
peak_r = peak_p = 0
while os.path.exists(f"/proc/{root}"):
    todo, seen = kids(root), set()  # the root is /usr/bin/time: not counted
    r = p = 0
    while todo:
        q = todo.pop()
        if q in seen:
            continue
        seen.add(q)
        todo += kids(q)
        try:
            for line in open(f"/proc/{q}/smaps_rollup"):
                if line.startswith("Rss:"): r += int(line.split()[1])
                elif line.startswith("Pss:"): p += int(line.split()[1])
        except OSError:
            pass
    peak_r, peak_p = max(peak_r, r), max(peak_p, p)
    time.sleep(0.1)
open(out, "w").write(f"{peak_r} {peak_p}\n")
'

# runs a sweep into $TMP/$1; prints "wall_s cpu_s peak_rss_kib peak_pss_kib" (the CPU times are the
# last line of time's file: before it comes "Command exited with non-zero status 1" when a variant
# failed)
measure() {
  local name=$1; shift
  local t0 t1 pid
  rm -rf "${TMP:?}/$name"
  t0=$(date +%s.%N)
  /usr/bin/time -f '%U %S' -o "$TMP/$name.cpu" "$CT" sweep "$TMP/late-fault-day.json" --runs "$RUNS" --same-seed -j"$JOBS" \
    --vary "$VARY" --out "$TMP/$name" "$@" >"$TMP/$name.log" 2>&1 &
  pid=$!
  python3 -c "$SAMPLER" "$pid" "$TMP/$name.mem" &
  wait "$pid" || true
  t1=$(date +%s.%N)
  wait  # the sampler, which ends with the sweep
  echo "$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf("%.2f", b - a) }') $(tail -1 "$TMP/$name.cpu" | awk '{ printf("%.2f", $1 + $2) }') $(cat "$TMP/$name.mem")"
}
median() { tr ' ' '\n' | sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }

UPTIME_START=$(uptime)
log "load at the start: $UPTIME_START"
# REPEATS pairs, from scratch then forked, one after the other: the machine's speed drifts by ~10 %
# over minutes (a virtual machine's shared host), so each figure is the median of its REPEATS runs and
# the pairs interleave. The outputs compared below are those of the first pair.
S_WALLS="" F_WALLS="" S_CPUS="" F_CPUS="" S_RSSS="" F_RSSS="" S_PSSS="" F_PSSS=""
for ((i = 1; i <= REPEATS; i++)); do
  log "pair $i of $REPEATS: $RUNS variants from scratch (--no-fork), -j$JOBS"
  read -r w c r p < <(measure "scratch$i" --no-fork)
  S_WALLS+=" $w" S_CPUS+=" $c" S_RSSS+=" $r" S_PSSS+=" $p"
  log "scratch: $w s wall; $RUNS variants forked (--fork), -j$JOBS"
  read -r w c r p < <(measure "fork$i" --fork)
  F_WALLS+=" $w" F_CPUS+=" $c" F_RSSS+=" $r" F_PSSS+=" $p"
  log "fork: $w s wall"
  if ((i > 1)); then rm -rf "${TMP:?}/scratch$i" "${TMP:?}/fork$i"; fi
done
mv "$TMP/scratch1" "$TMP/scratch"
mv "$TMP/fork1" "$TMP/fork"
S_WALL=$(echo $S_WALLS | median) F_WALL=$(echo $F_WALLS | median) S_CPU=$(echo $S_CPUS | median) F_CPU=$(echo $F_CPUS | median)
S_RSS=$(echo $S_RSSS | median) F_RSS=$(echo $F_RSSS | median) S_PSS=$(echo $S_PSSS | median) F_PSS=$(echo $F_PSSS | median)
UPTIME_END=$(uptime)

S_PASS=$(jq '.passed' "$TMP/scratch/sweep.json")
F_PASS=$(jq '.passed' "$TMP/fork/sweep.json")
FORKED=$(jq '.fork.forked' "$TMP/fork/sweep.json")
SAME_VERDICTS=$(jq -n --slurpfile a "$TMP/scratch/sweep.json" --slurpfile b "$TMP/fork/sweep.json" \
  '[range(0; $a[0].variants | length) | select($a[0].variants[.].passed == $b[0].variants[.].passed)] | length')
SAME_EVENTS=0
for d in "$TMP"/scratch/late-fault-day-*/; do
  n=$(basename "$d")
  cmp -s "$d/events.jsonl" "$TMP/fork/$n/events.jsonl" && SAME_EVENTS=$((SAME_EVENTS + 1))
done
SAME_HASH=$(jq -n --slurpfile a "$TMP/scratch/summary.json" --slurpfile b "$TMP/fork/summary.json" \
  '[range(0; $a[0].runs | length) | select($a[0].runs[.].state_hash == $b[0].runs[.].state_hash)] | length')
BASE_WALL=$(jq '.fork.base.wall_time_s' "$TMP/fork/sweep.json")
DAY_S=$(jq '.sim_time_s | . * 10 | round / 10' "$TMP/fork/base/report.json")
BASE_FAULT_T=$(jq ".timeline[$FAULT_INDEX].at" "$TMP/fork/base.json")
SPEEDUP=$(awk -v a="$S_WALL" -v b="$F_WALL" 'BEGIN { printf("%.2f", a / b) }')
CPU_RATIO=$(awk -v a="$S_CPU" -v b="$F_CPU" 'BEGIN { printf("%.2f", a / b) }')
MEAN_FORK_T=$(jq '[.variants[].fork.t // empty] | add / length | . * 10 | round / 10' "$TMP/fork/sweep.json")
# the median wall time of one variant, passed and failed ones apart (a failed run renders its evidence)
med() { jq "[.variants[] | select(.passed == $2) | .wall_time_s] | sort | if length == 0 then \"n/a\" else .[length / 2 | floor] end" "$TMP/$1/sweep.json"; }
S_MED_P=$(med scratch true); S_MED_F=$(med scratch false); F_MED_P=$(med fork true); F_MED_F=$(med fork false)
# how the failed variants ended (end_reason: quiet_after_failure spares them the rest of the day)
ends() { jq -r '[.variants[] | select(.passed == false) | .end_reason] | group_by(.) | map("\(length) \(.[0])") | if length == 0 then "none" else join(", ") end' "$TMP/$1/sweep.json"; }
S_ENDS=$(ends scratch); F_ENDS=$(ends fork)
verdict() { awk -v x="$1" -v lim="$2" 'BEGIN { print (x >= lim) ? "**met**" : "**not met**" }'; }
mib() { awk -v k="$1" 'BEGIN { printf("%.1f", k / 1024) }'; }

SECTION=$(cat <<EOF
<!-- fork-bench:start -->
## Forked sweeps (issue 19): checkpoint and fork

Written by \`bench/fork_bench.sh\` on $(date -u '+%Y-%m-%d %H:%M UTC') at commit $(git rev-parse --short HEAD)$(git diff --quiet HEAD -- . ':!BENCH.md' || echo ' (with local changes)'); every figure measured by it, in one run, one sweep after the other.
\`cargotwin sweep late-fault-day.json --runs $RUNS --same-seed -j$JOBS --vary $VARY\`: the default day plus a
motor fault of the left wheel (20 % torque for 5 s) starting between 130 and 190 s (the base's day: $DAY_S s),
with \`--no-fork\` (every variant from t = 0) and with \`--fork\` (the base runs once, with the fault at the
latest variant's start, $BASE_FAULT_T s; each variant is forked off it just before its own fault).
$REPEATS pairs of sweeps, each pair from scratch then forked; each
figure is the median of its $REPEATS runs (the machine's speed drifts by ~10 % over minutes). Every
run's wall time, s: --no-fork$S_WALLS; --fork$F_WALLS. Memory sampled by one process at 10 Hz.

Load while measuring (\`uptime\`): at the start \`$UPTIME_START\`; at the end \`$UPTIME_END\`.

| figure | --no-fork | --fork | ratio |
|---|---|---|---|
| wall time of the whole sweep (median), s | $S_WALL | $F_WALL | $SPEEDUP x |
| CPU time of the sweep and its runs (user + system; median), s | $S_CPU | $F_CPU | $CPU_RATIO x |
| peak memory of the process tree, sum of RSS (median), MiB | $(mib "$S_RSS") | $(mib "$F_RSS") | |
| peak memory of the process tree, sum of PSS (shared pages shared out; median), MiB | $(mib "$S_PSS") | $(mib "$F_PSS") | |
| variants passed | $S_PASS / $RUNS | $F_PASS / $RUNS | |
| one passed variant's wall time (median), s | $S_MED_P | $F_MED_P | |
| one failed variant's wall time (median; it renders its failure evidence, the same work in both), s | $S_MED_F | $F_MED_F | |
| how the failed variants ended (end_reason) | $S_ENDS | $F_ENDS | |

Forked: $FORKED of $RUNS variants, on average at t = $MEAN_FORK_T s; the base's own run took $BASE_WALL s of wall time
(mostly waiting for a free job). Identical verdicts: $SAME_VERDICTS / $RUNS; events.jsonl byte-identical:
$SAME_EVENTS / $RUNS; state_hash equal: $SAME_HASH / $RUNS.

| target | measured | verdict |
|---|---|---|
| --fork at least 3x less wall time | $SPEEDUP x | $(verdict "$SPEEDUP" 3) |
| identical verdicts | $SAME_VERDICTS / $RUNS | $(verdict "$SAME_VERDICTS" "$RUNS") |
<!-- fork-bench:end -->
EOF
)

if grep -q '<!-- fork-bench:start -->' "$OUT"; then
  printf '%s\n' "$SECTION" >"$TMP/section.md"
  awk -v f="$TMP/section.md" '
    /<!-- fork-bench:start -->/ { while ((getline l < f) > 0) print l; skip = 1; next }
    /<!-- fork-bench:end -->/ { skip = 0; next }
    !skip { print }' "$OUT" >"$TMP/bench.md"
  cp "$TMP/bench.md" "$OUT"
else
  printf '\n%s\n' "$SECTION" >>"$OUT"
fi
log "wrote the section of $OUT: scratch $S_WALL s, fork $F_WALL s ($SPEEDUP x), verdicts identical $SAME_VERDICTS/$RUNS"
