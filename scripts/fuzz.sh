#!/usr/bin/env bash
# runs the libFuzzer targets of tests/fuzz, one after the other, each for SECONDS.
# usage: scripts/fuzz.sh BUILD_DIR SECONDS [TARGET...]    (targets: scenario layout products payload qakline)
#   BUILD_DIR is configured with -DCARGOTWIN_FUZZ=ON and clang, e.g.
#   CC=clang-14 CXX=clang++-14 cmake -S . -B build-asan -DCARGOTWIN_SANITIZE=ON -DCARGOTWIN_FUZZ=ON
#   cmake --build build-asan -j2 --target fuzz_scenario fuzz_layout fuzz_products fuzz_payload fuzz_qakline
# The corpus grows in BUILD_DIR/fuzz/<target>/corpus (seeded from the repository: tests/fuzz/corpus,
# the catalog, the layouts, tests/bad-inputs); a finding is written to BUILD_DIR/fuzz/<target>/ as
# crash-*, timeout-* or oom-*, and the script exits 1. Each target's log: BUILD_DIR/fuzz/<target>.log.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "$1" && pwd)"
seconds="$2"
shift 2
targets=("$@")
[[ ${#targets[@]} -gt 0 ]] || targets=(scenario layout products payload qakline)
status=0
for t in "${targets[@]}"; do
  bin="$build/fuzz_$t"
  work="$build/fuzz/$t"
  mkdir -p "$work/corpus"
  seeds=("$root/tests/fuzz/corpus/$t")
  dict=()
  case "$t" in
    scenario) seeds+=("$root/scenarios/catalog" "$root/tests/bad-inputs"); dict=(-dict="$root/tests/fuzz/scenario.dict") ;;
    layout) seeds+=("$root/scenarios/layouts"); dict=(-dict="$root/tests/fuzz/scenario.dict") ;;
    products) seeds+=("$root/scenarios/catalog/data"); dict=(-dict="$root/tests/fuzz/scenario.dict") ;;
    payload) dict=(-dict="$root/tests/fuzz/payload.dict") ;;
    qakline) dict=(-dict="$root/tests/fuzz/qak.dict") ;;
    *) echo "fuzz.sh: unknown target $t (scenario, layout, products, payload, qakline)" >&2; exit 2 ;;
  esac
  existing=()
  for s in "${seeds[@]}"; do [[ -d $s ]] && existing+=("$s"); done
  # from a scratch folder: a relative path inside an input must not find the repository's files
  scratch="$(mktemp -d)"
  echo "fuzz_$t: ${seconds}s" >&2
  if ! (cd "$scratch" && "$bin" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=8192 \
          -print_final_stats=1 -artifact_prefix="$work/" "${dict[@]}" "$work/corpus" "${existing[@]}") \
          > "$build/fuzz/$t.log" 2>&1; then
    echo "fuzz_$t: FINDING (see $build/fuzz/$t.log and $work/)" >&2
    tail -n 40 "$build/fuzz/$t.log" >&2
    status=1
  fi
  grep -E "^stat::number_of_executed_units|^stat::peak_rss_mb|^#[0-9]+ +DONE" "$build/fuzz/$t.log" >&2 || true
  rm -rf "$scratch"
done
exit $status
