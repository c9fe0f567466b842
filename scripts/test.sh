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

echo "== benchmark smoke run"
.venv/bin/python bench/run_benchmarks.py --smoke --binary "$BUILD/bench/bench_collision" --out "$BUILD/bench_smoke.json"

.venv/bin/python bench/bench_agreement.py --smoke --binary "$BUILD/tests/cpp/armada_tests" --out "$BUILD/bench_agreement_smoke.json"
.venv/bin/python bench/bench_tasks.py --smoke --out "$BUILD/bench_tasks_smoke.json"
.venv/bin/python bench/bench_task_memory.py --smoke --out "$BUILD/bench_task_memory_smoke.json"
.venv/bin/python bench/bench_planning.py --smoke --out "$BUILD/bench_planning_smoke.json"
OMP_NUM_THREADS=1 .venv/bin/python bench/bench_policy.py --smoke --out "$BUILD/bench_policy_smoke.json"
.venv/bin/python bench/bench_inference.py --smoke --out "$BUILD/bench_inference_smoke.json"
.venv/bin/python bench/bench_safety.py --smoke --out "$BUILD/bench_safety_smoke.json"
.venv/bin/python bench/bench_workcell.py --smoke --out "$BUILD/bench_workcell_smoke.json"
OMP_NUM_THREADS=2 .venv/bin/python bench/bench_sac.py --smoke --out "$BUILD/bench_sac_smoke.json"
.venv/bin/python bench/bench_env.py --smoke --binary "$BUILD/bench/bench_env" --out "$BUILD/bench_env_smoke.json"
.venv/bin/python bench/bench_confirmations.py --smoke --out "$BUILD/bench_confirmations_smoke.json"
.venv/bin/python bench/bench_ray.py --smoke --out "$BUILD/bench_ray_smoke.json"
.venv/bin/python bench/bench_soak.py --smoke --out "$BUILD/bench_soak_smoke.json"
# The A/B script against itself (a real comparison needs a build of the earlier commit: see its docstring).
.venv/bin/python bench/bench_hot_path.py --smoke --before "$BUILD/bench/bench_env" --after "$BUILD/bench/bench_env" \
  --collision "$BUILD/bench/bench_collision" --out "$BUILD/bench_hot_path_smoke.json"

echo "== Python tests ($JOBS workers; the tests of one file run in one worker)"
.venv/bin/python -m pytest -q -n "$JOBS" --dist loadfile tests/python

echo "== docs site (mkdocs, warnings as errors)"
.venv/bin/mkdocs build --strict --quiet --site-dir "$PWD/$BUILD/site"
