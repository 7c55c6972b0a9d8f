#!/usr/bin/env bash
# Builds the `fuzz` preset (libFuzzer + ASan + UBSan, clang-14) and runs every fuzz target of
# tests/fuzz for a bounded time: first its saved regressions, then fuzzing from its seed corpus.
#
#   scripts/fuzz.sh [--seconds N] [--no-build] [TARGET...]
#
# --seconds N (or FUZZ_SECONDS=N): fuzzing time per target, default 40 (the whole stage, a cold
# build included, then fits in 10 minutes on 2 cores). TARGETs: safetensors ngsim dataset
# checkpoint predict stream scene_json sumo_fcd flagfile (default: all). A crash, leak, timeout (> 10 s on one
# input), out-of-memory (> 2048 MB), sanitizer report or broken invariant fails the script;
# the input that did it is left in build/fuzz/artifacts/TARGET/. New corpus entries go to
# build/fuzz/corpus/TARGET (the seeds in the repository are never written).
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=${FUZZ_SECONDS:-40}
build=1
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds=${2:?--seconds needs a value}; shift 2 ;;
    --seconds=*) seconds=${1#--seconds=}; shift ;;
    --no-build) build=0; shift ;;
    -h|--help) sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "fuzz.sh: unknown flag $1 (--seconds N, --no-build)" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
if ! [[ "$seconds" =~ ^[1-9][0-9]*$ ]]; then
  echo "fuzz.sh: --seconds must be a positive whole number of seconds, not '$seconds'" >&2
  exit 2
fi
all=(safetensors ngsim sumo_fcd dataset checkpoint predict stream scene_json flagfile)
[ ${#targets[@]} -gt 0 ] || targets=("${all[@]}")
for t in "${targets[@]}"; do
  [ -f "tests/fuzz/${t}_fuzzer.cc" ] || { echo "fuzz.sh: no target '$t' (${all[*]})" >&2; exit 2; }
done

out=build/fuzz
if [ "$build" = 1 ]; then
  bash scripts/install-deps.sh
  start=$(date +%s)
  cmake --preset fuzz >/dev/null
  cmake --build --preset fuzz -j "$(nproc)"
  echo "fuzz.sh: build took $(( $(date +%s) - start )) s"
fi

# Symbolised reports; a leak or any UBSan finding is fatal (the build also sets
# -fno-sanitize-recover).
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:symbolize=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export ASAN_SYMBOLIZER_PATH=${ASAN_SYMBOLIZER_PATH:-$(command -v llvm-symbolizer-14 || command -v llvm-symbolizer || true)}
[ -n "$ASAN_SYMBOLIZER_PATH" ] || unset ASAN_SYMBOLIZER_PATH

failed=()
rows=()
for t in "${targets[@]}"; do
  bin=$out/tests/fuzz/${t}_fuzzer
  artifacts=$out/artifacts/$t
  corpus=$out/corpus/$t
  log=$out/logs/$t.log
  mkdir -p "$artifacts" "$corpus" "$out/logs"
  limits=(-rss_limit_mb=2048 -timeout=10 -artifact_prefix="$artifacts/")
  dict=()
  [ -f "tests/fuzz/$t.dict" ] && dict=(-dict="tests/fuzz/$t.dict")

  regressions=(tests/fuzz/$t/regressions/*)
  if [ -e "${regressions[0]}" ]; then
    if ! "$bin" "${limits[@]}" "${regressions[@]}" >"$out/logs/$t.regressions.log" 2>&1; then
      echo "fuzz.sh: $t: a saved regression fails again (see $out/logs/$t.regressions.log)" >&2
      tail -n 30 "$out/logs/$t.regressions.log" >&2
      failed+=("$t")
      rows+=("$(printf '%-12s %12s %8s %7s %7s  %s' "$t" - - - - "REGRESSION")")
      continue
    fi
  fi

  echo "== fuzz $t (${seconds} s)"
  status=OK
  if ! "$bin" "${limits[@]}" "${dict[@]}" -max_total_time="$seconds" -print_final_stats=1 \
      "$corpus" "tests/fuzz/$t/corpus" >"$log" 2>&1; then
    status="FAILED"
    failed+=("$t")
    echo "fuzz.sh: $t failed; the input is in $artifacts/ (log: $log)" >&2
    grep -E 'ERROR|FUZZ_CHECK|runtime error|SUMMARY|Test unit written' "$log" | head -n 20 >&2 || true
  fi
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -n 1)
  cov=$(grep -oE "cov: [0-9]+" "$log" | tail -n 1 | cut -d" " -f2 || true)
  ft=$(grep -oE "ft: [0-9]+" "$log" | tail -n 1 | cut -d" " -f2 || true)
  rows+=("$(printf '%-12s %12s %8s %7s %7s  %s' "$t" "${execs:--}" "${rate:--}" "${cov:--}" \
    "${ft:--}" "$status")")
done

echo
printf '%-12s %12s %8s %7s %7s  %s\n' target executions exec/s cov ft result
printf '%s\n' "${rows[@]}"
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz.sh: FAILED: ${failed[*]} (reproducers in $out/artifacts/; docs/FUZZING.md)" >&2
  exit 1
fi
