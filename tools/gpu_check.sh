#!/usr/bin/env bash
# The GPU check in one call: builds (tools/setup.sh), then on every Vulkan
# GPU of the machine and on lavapipe (Mesa's CPU driver) runs the
# device-against-reference tests, `linktrack bench engine` and `linktrack
# bench track`, and prints one table, a row per device. Without a GPU it says
# so and prints the lavapipe row. Each step has a time limit, so the whole
# check ends within about 10 minutes.
#
#   tools/gpu_check.sh              build, then check
#   tools/gpu_check.sh --no-build   check the build that is there
#   tools/gpu_check.sh --quick      fewer runs (for testing the script itself)
#
# Exit status: 0 when every test passed and every device agreed with the
# C++ reference, 1 otherwise, 2 on bad usage or a failed build.
set -uo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
BUILD=1
QUICK=0
for a in "$@"; do
  case "$a" in
    --no-build) BUILD=0 ;;
    --quick) QUICK=1 ;;
    *) echo "usage: tools/gpu_check.sh [--no-build] [--quick]" >&2; exit 2 ;;
  esac
done
PY=.venv/bin/python
TESTS=build/py/tests/linktrack_tests
LOG=$(mktemp -d "${TMPDIR:-/tmp}/linktrack-gpu-check.XXXXXX")
step() { printf '\n== %s\n' "$*"; }
# One deadline for the whole check (SECONDS counts from the start): each step
# gets its own limit or what is left, whichever is less.
DEADLINE=${LINKTRACK_GPU_CHECK_SECONDS:-580}
limit() { local left=$((DEADLINE - SECONDS)); ((left < $1)) && echo $((left > 1 ? left : 1)) || echo "$1"; }

if ((BUILD)); then
  step "building (tools/setup.sh; log in $LOG/setup.log)"
  if ! timeout "$(limit 300)" bash tools/setup.sh >"$LOG/setup.log" 2>&1; then
    tail -n 30 "$LOG/setup.log"
    echo "gpu_check: the build failed (log: $LOG/setup.log)" >&2
    exit 2
  fi
fi
if [ ! -x "$PY" ] || [ ! -x "$TESTS" ]; then
  echo "gpu_check: no build here (.venv and $TESTS): run without --no-build" >&2
  exit 2
fi

# The devices: name <TAB> type, one a line (type "cpu" for lavapipe).
DEVICES=$("$PY" -c '
import linktrack
for d in linktrack._core.vulkan_devices():
    print(d["name"] + "\t" + d["type"])
' 2>"$LOG/devices.err") || { cat "$LOG/devices.err" >&2; echo "gpu_check: no Vulkan driver" >&2; exit 2; }
step "Vulkan devices"
printf '%s\n' "$DEVICES"
GPUS=() CPUS=()
while IFS=$'\t' read -r name type; do
  [ -z "$name" ] && continue
  if [ "$type" = cpu ]; then CPUS+=("$name"); else GPUS+=("$name"); fi
done <<<"$DEVICES"
if ((${#GPUS[@]} == 0)); then
  echo "no GPU found: only the lavapipe row (a CPU Vulkan driver) follows"
fi
CHECK=("${GPUS[@]}")
((${#CPUS[@]})) && CHECK+=("${CPUS[0]}")
if ((${#CHECK[@]} == 0)); then
  echo "gpu_check: no Vulkan device to check" >&2
  exit 2
fi

# The device-against-reference tests (C++ and Python) with the device forced;
# --quick: one of each, a 3x3 grid and a few frames.
if ((QUICK)); then
  ENGINE_RUNS=2 GRID=1 TRACK_FRAMES=4
  FILTER='Vulkan.AddArraysMatchesCpu:EngineAgreement.BestSelectionOnDeviceMatchesReference'
  PYTEST_K=(-k device_agrees)
else
  ENGINE_RUNS=20 GRID=7 TRACK_FRAMES=0
  FILTER='Vulkan.*:EngineAgreement.*:RenderCpuVsDevice.*:Engine.*'
  PYTEST_K=()
fi
TRACK_RUNS=1
ROWS=()
STATUS=0
for dev in "${CHECK[@]}"; do
  if ((DEADLINE - SECONDS < 30)); then
    ROWS+=("${dev:0:34}	(not checked: the time was up)")
    STATUS=1
    continue
  fi
  safe=$(printf '%s' "$dev" | tr -c 'A-Za-z0-9' '_')
  step "$dev"
  tests="passed"
  if ! LINKTRACK_VK_DEVICE="$dev" timeout "$(limit 120)" "$TESTS" --gtest_filter="$FILTER" --gtest_brief=1 \
      >"$LOG/cpp_$safe.log" 2>&1; then
    tests="C++ FAILED"
    STATUS=1
  fi
  if ! LINKTRACK_VK_DEVICE="$dev" timeout "$(limit 60)" "$PY" -m pytest -q -x "${PYTEST_K[@]}" tests/python/test_engine.py \
      >"$LOG/py_$safe.log" 2>&1; then
    tests=$([ "$tests" = passed ] && echo "Python FAILED" || echo "C++, Python FAILED")
    STATUS=1
  fi
  echo "tests: $tests (logs: $LOG/cpp_$safe.log, $LOG/py_$safe.log)"
  row=$(LINKTRACK_VK_DEVICE="$dev" timeout "$(limit 150)" "$PY" - "$dev" "$ENGINE_RUNS" "$GRID" "$TRACK_RUNS" "$TRACK_FRAMES" "$tests" \
        2>"$LOG/bench_$safe.err" <<'EOF'
import sys
from linktrack.bench import bench_engine, bench_track
dev, tests = sys.argv[1], sys.argv[6]
engine_runs, grid, track_runs, track_frames = (int(v) for v in sys.argv[2:6])
e = bench_engine(A=grid, B=grid, runs=engine_runs, warmup=2, devices="vulkan", device=dev)
a = e["agreement"]
ok = a is not None and a["ok"]
cells = [dev[:34], tests]
if ok:
    row = next(iter(e["rows"].values()))
    s = row["split_ms"]
    cells += ["OK", f"{row['ms']['median']:.2f}", f"{s['upload_ms']:.2f}", f"{s['dispatch_ms']:.2f}", f"{s['readback_ms']:.2f}"]
else:
    cells += ["FAILED", "-", "-", "-", "-"]
t = bench_track(runs=track_runs, frames=track_frames or None, device=dev)
acc = t["accuracy"]
cells += [f"{t['stages']['total_ms']['median']:.2f}", f"{t['fps']:.1f}",
          "-" if acc is None else f"{100 * acc['in_view']['success']:.1f}%"]
print("\t".join(cells))
sys.exit(0 if ok else 1)
EOF
  ) || { STATUS=1; [ -z "$row" ] && row="${dev:0:34}	$tests	(bench failed: $LOG/bench_$safe.err)"; }
  echo "$row"
  ROWS+=("$row")
done

step "summary ($(date -u '+%Y-%m-%d %H:%M UTC'), $(nproc) CPU cores; engine: ${ENGINE_RUNS} runs of the sample's links x $(((2 * GRID + 1) * (2 * GRID + 1))) templates; track: the sample$( ((TRACK_FRAMES)) && echo ", first $TRACK_FRAMES frames"))"
((${#GPUS[@]} == 0)) && echo "no GPU found: lavapipe only"
printf '%-35s %-18s %-9s %9s %8s %9s %9s %10s %7s %8s\n' device tests agreement engine_ms upload dispatch readback track_ms fps in_view
while IFS= read -r r; do
  IFS=$'\t' read -r -a c <<<"$r"
  printf '%-35s %-18s %-9s %9s %8s %9s %9s %10s %7s %8s\n' "${c[0]}" "${c[1]:-}" "${c[2]:-}" "${c[3]:-}" "${c[4]:-}" \
    "${c[5]:-}" "${c[6]:-}" "${c[7]:-}" "${c[8]:-}" "${c[9]:-}"
done < <(printf '%s\n' "${ROWS[@]}")
echo "logs: $LOG"
exit $STATUS
