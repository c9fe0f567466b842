#!/usr/bin/env bash
# The portable wheel, built and tested as a user gets it: `pip wheel .` (pyproject.toml's build:
# armada._core once per x86-64 level), installed into a clean virtual environment, where
#  - importing armada loads the highest level this CPU runs, and each level the CPU runs
#    (ARMADA_ISA=LEVEL) computes what the developer's build (-march=native, .venv) computes:
#    tests/python/wheel_check.py, collision verdicts and distances, network and planner actions,
#    an env step;
#  - a level the CPU cannot run, or that is not an x86-64 level, is refused with the reason.
# Usage: scripts/check_wheel.sh  (after scripts/install.sh; JOBS compile jobs, default 2).
# The wheel is left in build/wheel-check/dist.
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS="${JOBS:-2}"
OUT=build/wheel-check
rm -rf "$OUT/dist" "$OUT/venv"
mkdir -p "$OUT"
echo "   building the wheel (pip wheel ., $JOBS jobs; build/wheel)"
CMAKE_BUILD_PARALLEL_LEVEL="$JOBS" .venv/bin/python -m pip wheel . --no-build-isolation --no-deps -q \
    -w "$OUT/dist" -C build-dir=build/wheel
wheel=$(ls "$OUT"/dist/armada-*.whl)
echo "   $(basename "$wheel"): $(unzip -l "$wheel" | grep -c '_isa/.*_core') builds of armada._core"
python3 -m venv "$OUT/venv"
"$OUT/venv/bin/python" -m pip install -q "$wheel"
py="$OUT/venv/bin/python"
check=tests/python/wheel_check.py
.venv/bin/python "$check" --write "$OUT/reference.json" >/dev/null
# From outside the repository, so that nothing but the venv's armada can be imported.
# The levels the wheel has builds of that this CPU runs.
levels=$(cd / && "$OLDPWD/$py" -c "from armada import _isa
print(*[lv for lv in _isa.supported_levels(_isa.cpu_flags()) if lv in _isa.builds()])")
best=$(cd / && "$OLDPWD/$py" -c "import armada; print(armada.isa)")
echo "   builds this CPU runs: $levels; armada loads $best by default"
[ "$best" = "${levels##* }" ] || { echo "expected the default build to be ${levels##* }"; exit 1; }
for level in $levels; do
  ARMADA_ISA="$level" "$py" "$check" --compare "$OUT/reference.json" --expect-isa "$level"
done
refused() {  # LEVEL MESSAGE: importing armada with ARMADA_ISA=LEVEL must fail, saying MESSAGE
  local got
  if got=$(cd / && ARMADA_ISA="$1" "$OLDPWD/$py" -c "import armada" 2>&1); then
    echo "ARMADA_ISA=$1 was not refused"; exit 1
  fi
  echo "$got" | grep -q "$2" || { echo "ARMADA_ISA=$1: expected '$2' in:"; echo "$got"; exit 1; }
  echo "   ARMADA_ISA=$1 is refused: $(echo "$got" | tail -1)"
}
refused x86-64-v9 "is not an x86-64 level"
for level in x86-64-v3 x86-64-v4; do
  case " $levels " in *" $level "*) ;; *) refused "$level" "this CPU cannot run it" ;; esac
done
echo "   the wheel passes"
