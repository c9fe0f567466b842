#!/usr/bin/env bash
# The fuzz campaign (scripts/fuzz.py) against an AddressSanitizer + UBSan build of the extension:
# armada is built with ARMADA_SANITIZE=ON into a virtual environment of its own (.venv-asan, build
# dir build/asan-ext), and Python runs with the ASan runtime preloaded, so a heap overflow, a
# use-after-free or undefined behaviour in the C++ core under any fuzzed input aborts the run with
# a report. Leak checking is off: CPython keeps allocations alive at exit by design.
# Usage: scripts/fuzz_asan.sh CASES OUT [fuzz.py options...]    e.g. scripts/fuzz_asan.sh 24000 docs/results/fuzz/fuzz-asan-result.json
set -euo pipefail
cd "$(dirname "$0")/.."
CASES="${1:?usage: scripts/fuzz_asan.sh CASES OUT [fuzz.py options]}"
OUT="${2:?usage: scripts/fuzz_asan.sh CASES OUT [fuzz.py options]}"
shift 2
PYTHON="${PYTHON:-python3}"
if [ ! -x .venv-asan/bin/python ]; then
  echo "[fuzz-asan] creating .venv-asan with $($PYTHON --version)"
  "$PYTHON" -m venv .venv-asan
fi
.venv-asan/bin/python -m pip install -q --upgrade pip
.venv-asan/bin/python -m pip install -q "scikit-build-core>=0.10" "pybind11>=2.12" "hypothesis>=6.100"
echo "[fuzz-asan] building armada with ASan + UBSan (build/asan-ext)"
.venv-asan/bin/python -m pip install -q --no-build-isolation -C cmake.define.ARMADA_SANITIZE=ON \
  -C build-dir=build/asan-ext -C cmake.build-type=RelWithDebInfo .
ASAN_LIB="$(gcc -print-file-name=libasan.so)"
UBSAN_LIB="$(gcc -print-file-name=libubsan.so)"
echo "[fuzz-asan] running $CASES cases with $ASAN_LIB preloaded"
# Run from outside the source tree, so that `import armada` is the sanitized install.
ROOT="$PWD"
cd /tmp
LD_PRELOAD="$ASAN_LIB $UBSAN_LIB" ASAN_OPTIONS="detect_leaks=0:abort_on_error=1" \
  UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1" \
  "$ROOT/.venv-asan/bin/python" "$ROOT/scripts/fuzz.py" --cases "$CASES" --out "$ROOT/$OUT" "$@"
