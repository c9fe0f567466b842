#!/usr/bin/env bash
# Runs every test: the C++ GoogleTest suite (optionally under ASan+UBSan), the CMake consumer
# project against an installed armada, the benchmark smoke run, and the Python tests.
# Usage: scripts/test.sh [--sanitize | --build-only]
#   --build-only: configure and build the C++ tree (library, tests, benchmarks) and stop; the
#   install script runs it, so that the test command's build is incremental.
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS="${JOBS:-2}"
SANITIZE=OFF
BUILD=build/cpp-tests
BUILD_ONLY=0
if [ "${1:-}" = "--build-only" ]; then
  BUILD_ONLY=1
elif [ "${1:-}" = "--sanitize" ]; then
  SANITIZE=ON
  BUILD=build/cpp-asan
  # Fewer agreement samples under the (10x slower) sanitizers.
  export ARMADA_AGREEMENT_SAMPLES="${ARMADA_AGREEMENT_SAMPLES:-10000}"
fi

if [ "$SANITIZE" = OFF ] && [ "$BUILD_ONLY" = 0 ]; then
  echo "== lint (ruff: pyproject.toml's rules)"
  .venv/bin/ruff check python tests bench scripts research
fi

echo "== C++ build ($BUILD, sanitizers $SANITIZE, warnings as errors)"
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DARMADA_BUILD_TESTS=ON -DARMADA_BUILD_BENCHMARKS=ON \
      -DARMADA_SANITIZE=$SANITIZE -DARMADA_WERROR=ON -DCMAKE_INSTALL_PREFIX="$PWD/$BUILD/install" >/dev/null
cmake --build "$BUILD" -j "$JOBS"
if [ "$BUILD_ONLY" = 1 ]; then
  exit 0
fi
echo "== C++ tests"
(cd "$BUILD" && ctest --output-on-failure -j "$JOBS")

if [ "$SANITIZE" = ON ]; then
  exit 0
fi

echo "== CMake consumer (find_package(armada COMPONENTS learn) against the installed library)"
cmake --install "$BUILD" >/dev/null
cmake -S tests/cmake_consumer -B "$BUILD/consumer" -DCMAKE_PREFIX_PATH="$PWD/$BUILD/install" >/dev/null
cmake --build "$BUILD/consumer" -j "$JOBS"
"$BUILD/consumer/armada_consumer"
"$BUILD/consumer/armada_learn_consumer" "$BUILD/consumer"

echo "== benchmark smoke runs and the docs site ($JOBS at a time; each one's output in $BUILD/smoke/NAME.log)"
mkdir -p "$BUILD/smoke"
logged() {  # NAME CMD...: runs CMD, its output in $BUILD/smoke/NAME.log, printed if it fails
  local name=$1; shift
  if "$@" >"$BUILD/smoke/$name.log" 2>&1; then
    echo "   $name: ok"
  else
    echo "   $name: FAILED"; cat "$BUILD/smoke/$name.log"; return 1
  fi
}
smoke() {  # NAME [ARGS...]: bench/NAME.py's smoke run, with OpenMP on one thread (two run side by side)
  local name=$1; shift
  logged "$name" env OMP_NUM_THREADS=1 .venv/bin/python "bench/$name.py" --smoke "$@" --out "$BUILD/smoke/$name.json"
}
docs() {  # the docs site, warnings as errors
  logged docs .venv/bin/mkdocs build --strict --quiet --site-dir "$PWD/$BUILD/site"
}
JOBS_LIST=(  # one command each, the longest first
  "smoke bench_ray"
  "docs"
  "smoke run_benchmarks --binary $BUILD/bench/bench_collision"
  "smoke bench_agreement --binary $BUILD/tests/cpp/armada_tests"
  "smoke bench_tasks" "smoke bench_task_memory" "smoke bench_planning" "smoke bench_policy" "smoke bench_inference"
  "smoke bench_safety" "smoke bench_workcell" "smoke bench_sac" "smoke bench_env --binary $BUILD/bench/bench_env"
  "smoke bench_confirmations" "smoke bench_soak" "smoke bench_onnx"
  # The A/B script against itself (a real comparison needs a build of the earlier commit: see its docstring).
  "smoke bench_hot_path --before $BUILD/bench/bench_env --after $BUILD/bench/bench_env --collision $BUILD/bench/bench_collision"
)
running=0
failed=0
for entry in "${JOBS_LIST[@]}"; do
  if [ "$running" -ge "$JOBS" ]; then
    wait -n || failed=1
    running=$((running - 1))
  fi
  # shellcheck disable=SC2086  # each entry is a function and its arguments, split on spaces
  $entry &
  running=$((running + 1))
done
while [ "$running" -gt 0 ]; do
  wait -n || failed=1
  running=$((running - 1))
done
if [ "$failed" != 0 ]; then
  echo "a benchmark smoke run or the docs build failed"; exit 1
fi

echo "== Python tests ($JOBS workers; the tests of one file run in one worker, the longest files first)"
.venv/bin/python -m pytest -q -n "$JOBS" --dist loadfile --no-loadscope-reorder tests/python

echo "== portable wheel (scripts/check_wheel.sh: pip wheel ., a clean venv, every x86-64 level this CPU runs)"
if [ "${ARMADA_SKIP_WHEEL:-0}" = 1 ]; then
  echo "   SKIPPED: ARMADA_SKIP_WHEEL=1 (the wheel is not checked)"
else
  JOBS="$JOBS" scripts/check_wheel.sh
fi
