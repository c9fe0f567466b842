"""The choice of the core's build for a CPU (armada._isa): a portable wheel holds one build per
x86-64 level and loads the best the CPU runs; scripts/check_wheel.sh tests a real wheel."""

import pytest

import armada
from armada import _isa

CPUINFO = """processor\t: 0
vendor_id\t: AuthenticAMD
flags\t\t: fpu sse sse2 cx16 lahf_lm popcnt sse4_1 sse4_2 ssse3 avx avx2 bmi1 bmi2 f16c fma abm movbe xsave
bogomips\t: 4000
"""
V2 = {"sse2", "cx16", "lahf_lm", "popcnt", "sse4_1", "sse4_2", "ssse3"}
V3 = V2 | {"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave"}
V4 = V3 | {"avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"}


def test_flags_come_from_the_first_flags_line():
    assert _isa.cpu_flags(CPUINFO) == V3 | {"fpu", "sse"}
    assert _isa.cpu_flags("processor : 0\n") == set()
    assert "sse2" in _isa.cpu_flags()  # this machine's own /proc/cpuinfo (every x86-64 CPU has SSE2)


def test_levels_build_on_each_other():
    assert _isa.supported_levels(set()) == ["x86-64"]
    assert _isa.supported_levels(V2) == ["x86-64", "x86-64-v2"]
    assert _isa.supported_levels(V4) == list(_isa.LEVELS)
    # AVX-512 without the AVX2 level below it is no level 4.
    assert _isa.supported_levels(V2 | (V4 - V3)) == ["x86-64", "x86-64-v2"]
    assert _isa.supported_levels(V3 - {"fma"}) == ["x86-64", "x86-64-v2"]


def test_the_best_build_the_cpu_runs_is_chosen():
    built = ["x86-64", "x86-64-v3", "x86-64-v4"]
    assert _isa.choose(built, V4) == "x86-64-v4"
    assert _isa.choose(built, V3) == "x86-64-v3"
    assert _isa.choose(built, V2) == "x86-64"  # no v2 build: the baseline
    assert _isa.choose(built, V4, "x86-64-v3") == "x86-64-v3"


def test_a_request_the_build_or_cpu_cannot_meet_is_refused_with_the_reason():
    built = ["x86-64", "x86-64-v3", "x86-64-v4"]
    with pytest.raises(ImportError, match="not an x86-64 level"):
        _isa.choose(built, V4, "avx2")
    with pytest.raises(ImportError, match="no build for it"):
        _isa.choose(built, V4, "x86-64-v2")
    with pytest.raises(ImportError, match="cannot run it .*avx512bw"):
        _isa.choose(built, V3, "x86-64-v4")
    with pytest.raises(ImportError, match="none of this armada's builds"):
        _isa.choose(["x86-64-v4"], V3)


def test_this_build_is_the_machines_own():
    # scripts/install.sh builds for this machine: one _core, imported as armada._core.
    assert armada.isa == "native"
    assert armada._core.__name__ == "armada._core"
    assert _isa.builds() == {}
