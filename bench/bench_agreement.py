#!/usr/bin/env python3
"""The collision backends' agreement at full size: the GoogleTest agreement tests
(BackendAgreement.*: capsules / FCL / Bullet verdicts near contact, native against exact on
uniform and near-contact configurations) run on 100,000 configurations each, where the test
suite runs a seeded 10,000. Records each test's verdict and time.

Usage: python bench/bench_agreement.py --binary build/cpp-tests/tests/cpp/armada_tests \
           [--samples 100000] [--out bench/results/agreement.json] [--smoke]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

from bench_results import machine, write_json

TESTS = ("VerdictsAgreeOnNearContactConfigurations", "NativeGivesExactVerdictsOnUniformConfigurations",
         "NativeGivesExactVerdictsNearContact")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--binary", default="build/cpp-tests/tests/cpp/armada_tests", help="the GoogleTest binary")
    p.add_argument("--samples", type=int, default=100000, help="configurations per test")
    p.add_argument("--out", default="bench/results/agreement.json")
    p.add_argument("--smoke", action="store_true", help="2,000 configurations, to prove the script works")
    a = p.parse_args(argv)
    if not os.path.exists(a.binary):
        print(f"error: no test binary at {a.binary} (build with -DARMADA_BUILD_TESTS=ON)", file=sys.stderr)
        return 2
    samples = 2000 if a.smoke else a.samples
    if samples < 1:
        print("error: expected --samples >= 1", file=sys.stderr)
        return 2
    env = dict(os.environ, ARMADA_AGREEMENT_SAMPLES=str(samples))
    rows, failed = [], 0
    for name in TESTS:
        t0 = time.perf_counter()
        r = subprocess.run([a.binary, f"--gtest_filter=BackendAgreement.{name}"], env=env, capture_output=True,
                           text=True)
        seconds = time.perf_counter() - t0
        passed = r.returncode == 0 and "[  PASSED  ] 1 test" in r.stdout
        failed += not passed
        rows.append({"test": name, "samples": samples, "passed": passed, "seconds": round(seconds, 1)})
        print(f"  {name}: {'passed' if passed else 'FAILED'} on {samples} configurations in {seconds:.1f} s", flush=True)
        if not passed:
            print(r.stdout[-3000:], file=sys.stderr)
    write_json(a.out, {"machine": machine(), "threads": 1, "rows": rows, "smoke": a.smoke})
    print(f"wrote {a.out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
