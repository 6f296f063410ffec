#!/usr/bin/env bash
# Builds the libFuzzer harnesses of tests/fuzz (clang, AddressSanitizer and
# UndefinedBehaviorSanitizer, in build/fuzz) and runs each for SECONDS
# (default 60), seeded with tests/fuzz/corpus/<parser>/:
#   tools/fuzz.sh [SECONDS] [FUZZER...]     e.g. tools/fuzz.sh 600 stl obj
# First every committed input of the corpus and of tests/fuzz/crashes/ is run
# once (regressions), then the fuzzers. New inputs that the fuzzer finds go to
# build/fuzz/corpus/<parser>/ (not the repository); a crash, hang or sanitizer
# report leaves its input in build/fuzz/findings/<parser>/ and makes the script
# exit non-zero, with each fuzzer's executions and time printed.
# LINKTRACK_FUZZ_SEED=N fixes libFuzzer's random seed (CI does, so that a run
# is repeatable; default: a new seed each run).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
SECONDS_EACH=${1:-60}
shift || true
case "$SECONDS_EACH" in ''|*[!0-9]*) echo "usage: tools/fuzz.sh [SECONDS] [FUZZER...]" >&2; exit 2 ;; esac
ALL=(stl obj gltf glb arm urdf camera_json camera_yaml camera_xml tum tracker_config)
if (($#)); then FUZZERS=("$@"); else FUZZERS=("${ALL[@]}"); fi

# clang and libFuzzer come from Debian through tools/setup.sh's fuzz job, which runs this script.
if [ -z "${LINKTRACK_FUZZ_SETUP_DONE:-}" ] && { ! command -v clang++ >/dev/null ||
   ! ls /usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a >/dev/null 2>&1; }; then
  exec bash tools/setup.sh fuzz "$SECONDS_EACH" "${FUZZERS[@]}"
fi
BUILD=build/fuzz
cmake -S tests/fuzz -B "$BUILD" -G Ninja -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$BUILD" -- -j "${CMAKE_BUILD_PARALLEL_LEVEL:-$(nproc)}"

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$ROOT/tests/fuzz/lsan.supp:print_suppressions=0}
failed=()
for f in "${FUZZERS[@]}"; do
  bin="$BUILD/fuzz_$f"
  [ -x "$bin" ] || { echo "tools/fuzz.sh: no fuzzer '$f' (have: ${ALL[*]})" >&2; exit 2; }
  seeds="tests/fuzz/corpus/$f"
  work="$BUILD/corpus/$f"
  findings="$BUILD/findings/$f"
  mkdir -p "$work" "$findings"
  regress=("$seeds")
  [ -d "tests/fuzz/crashes/$f" ] && regress+=("tests/fuzz/crashes/$f")
  log="$BUILD/fuzz_$f.log"
  # One pass over the committed inputs, then SECONDS of fuzzing from them.
  if ! "$bin" -runs=0 -artifact_prefix="$findings/" "${regress[@]}" >"$log" 2>&1 ||
     ! "$bin" -max_total_time="$SECONDS_EACH" -timeout=10 -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 \
         -seed="${LINKTRACK_FUZZ_SEED:-0}" -artifact_prefix="$findings/" "$work" "$seeds" >>"$log" 2>&1; then
    failed+=("$f")
    echo "fuzz_$f: FOUND a problem (input in $findings/, log $log):"
    grep -m3 -E "ERROR|runtime error|terminate|deadly|timeout" "$log" | sed 's/^/  /' || true
    continue
  fi
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -n 1)
  echo "fuzz_$f: ${execs:-?} executions in ${SECONDS_EACH} s, ${cov:-cov: ?}, nothing found"
done
if ((${#failed[@]})); then
  echo "tools/fuzz.sh: findings in: ${failed[*]}" >&2
  exit 1
fi
