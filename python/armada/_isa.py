"""Which build of the C++ core ``armada._core`` this process loads.

A build for one machine (the default of ``scripts/install.sh`` and of CMake: ``-march=native``)
has one ``armada/_core*.so``, and this module leaves it to the import system. A portable wheel
(``pip wheel .``: CMake's ``ARMADA_ISA_VARIANTS``, see the install guide) has one ``_core`` per
x86-64 level instead, in ``armada/_isa/<level>/``; :func:`load` picks the highest level this CPU
runs and registers it as ``armada._core`` before anything imports it, so that every
``from armada import _core`` gets the same module. The environment variable ``ARMADA_ISA``
names a level to load instead (for example to compare builds): a level the wheel lacks or the
CPU cannot run is refused with the reason.

The levels are the x86-64 psABI's (GCC's ``-march`` names): ``x86-64`` (SSE2, every x86-64
CPU), ``x86-64-v2`` (SSE4.2, POPCNT), ``x86-64-v3`` (AVX2, FMA, BMI2) and ``x86-64-v4``
(AVX-512 F/BW/CD/DQ/VL).
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

#: The CPU flags (as Linux's /proc/cpuinfo names them) each x86-64 level needs beyond the one
#: below it.
LEVEL_FLAGS = {
    "x86-64": (),
    "x86-64-v2": ("cx16", "lahf_lm", "popcnt", "sse4_1", "sse4_2", "ssse3"),
    "x86-64-v3": ("avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave"),
    "x86-64-v4": ("avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"),
}
LEVELS = tuple(LEVEL_FLAGS)

#: The build this process loaded (``armada.isa``): ``"native"`` (one build, for the machine it
#: was built on) or the x86-64 level of a portable wheel's build; set by :func:`load`, which
#: runs when armada is imported.
loaded = "native"


def cpu_flags(cpuinfo: str | None = None) -> set[str]:
    """The CPU's feature flags, from the first ``flags`` line of ``/proc/cpuinfo`` (or of the
    text given). Empty where there is none (not Linux on x86-64)."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            return set()
    for line in cpuinfo.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "flags":
            return set(value.split())
    return set()


def supported_levels(flags: set[str]) -> list[str]:
    """The x86-64 levels a CPU with these flags runs, lowest first (``x86-64`` always: the
    package is built for x86-64 only)."""
    out, have = [], True
    for level, needs in LEVEL_FLAGS.items():
        have = have and all(f in flags for f in needs)
        if have:
            out.append(level)
    return out


def choose(available: list[str], flags: set[str], requested: str | None = None) -> str:
    """The level to load among the builds ``available``: ``requested`` (it must be built and
    run on this CPU), else the highest that is built and that the CPU runs."""
    runs = supported_levels(flags)
    if requested:
        if requested not in LEVEL_FLAGS:
            raise ImportError(f"ARMADA_ISA={requested!r} is not an x86-64 level: expected one of {', '.join(LEVELS)}")
        if requested not in available:
            raise ImportError(f"ARMADA_ISA={requested!r}: this armada has no build for it "
                              f"(it has {', '.join(available) or 'none'})")
        if requested not in runs:
            missing = sorted(f for lv in LEVELS[:LEVELS.index(requested) + 1] for f in LEVEL_FLAGS[lv] if f not in flags)
            raise ImportError(f"ARMADA_ISA={requested!r}: this CPU cannot run it (it lacks {', '.join(missing)})")
        return requested
    usable = [lv for lv in runs if lv in available]
    if not usable:
        raise ImportError(f"none of this armada's builds ({', '.join(available) or 'none'}) runs on this CPU "
                          f"(it runs {', '.join(runs)})")
    return usable[-1]


def builds() -> dict[str, Path]:
    """The portable wheel's builds of ``_core``, by x86-64 level, lowest first (empty for a
    build for one machine)."""
    variants = Path(__file__).resolve().parent / "_isa"
    out = {}
    for level in LEVELS:
        found = sorted((variants / level.replace("-", "_")).glob("_core*.so"))
        if found:
            out[level] = found[0]
    return out


def load() -> str:
    """Registers the ``_core`` build for this CPU as ``armada._core`` (a portable wheel), or
    does nothing (a build for one machine); returns :data:`loaded`."""
    global loaded
    if "armada._core" in sys.modules:
        return loaded
    found = builds()
    if not found:
        if os.environ.get("ARMADA_ISA"):
            raise ImportError(f"ARMADA_ISA={os.environ['ARMADA_ISA']!r}: this armada is a build for one machine "
                              "(no armada/_isa), so there is no other build to load")
        return loaded
    level = choose(list(found), cpu_flags(), os.environ.get("ARMADA_ISA") or None)
    spec = importlib.util.spec_from_file_location("armada._core", found[level])
    module = importlib.util.module_from_spec(spec)
    sys.modules["armada._core"] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules["armada._core"]
        raise
    setattr(sys.modules[__package__], "_core", module)
    loaded = level
    return loaded


load()
