#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine for armada: system packages, then a virtual environment at
# .venv in the repository root with armada installed editable with its test extras.
# Usage: scripts/install.sh [--tests]  (idempotent; re-running only rebuilds what changed)
#   --tests: also build the C++ library's test and benchmark tree (build/cpp-tests), which
#   scripts/test.sh then only rebuilds where the sources changed.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(build-essential cmake pkg-config libeigen3-dev libyaml-cpp-dev libfcl-dev libccd-dev
          libbullet-dev libompl-dev libboost-serialization-dev libboost-filesystem-dev libboost-system-dev
          libboost-program-options-dev libtorch-dev libopenblas-dev libgtest-dev libbenchmark-dev)
# The tests also load the 3D viewer's page in headless Chromium.
[ "${1:-}" = "--tests" ] && PACKAGES+=(chromium)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "[install] apt packages: ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}"
fi

PYTHON="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  echo "[install] creating .venv with $($PYTHON --version)"
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q "scikit-build-core>=0.10" "pybind11>=2.12"
echo "[install] building and installing armada (editable, with test extras, for this machine's CPU)"
# For this machine (-march=native), not the portable wheel's build per x86-64 level (pyproject.toml).
.venv/bin/python -m pip install -q --no-build-isolation -C cmake.define.ARMADA_NATIVE_ARCH=ON \
    -C cmake.define.ARMADA_ISA_VARIANTS= -e ".[test]"
.venv/bin/python -c "import armada; print('[install] armada', armada.__version__, 'backends', armada.available_collision_backends())"
if [ "${1:-}" = "--tests" ]; then
  echo "[install] building the C++ library, its tests and benchmarks (build/cpp-tests)"
  scripts/test.sh --build-only
fi
