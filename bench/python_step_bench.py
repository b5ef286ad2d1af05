#!/usr/bin/env python3
"""Overhead of the Python module: CPU time of Integrator.step(n) called from
Python against the same n steps in a plain C++ loop (liebeam._cpp_loop_seconds,
a fresh integrator of the same config), measured alternately in one run.

    PYTHONPATH=build/python /usr/bin/python3 bench/python_step_bench.py [--reps 5]

Prints one row per case: the median CPU time per step of each, and their
ratio (python / C++; 1.05 is 5 % overhead)."""

import argparse
import statistics
import time

import liebeam

CASES = [
    ("flying-beam explicit N=32", "flying-beam",
     {"beam.elements": 32, "integrator.scheme": "explicit"}, 4000),
    ("flying-beam energy-momentum N=32", "flying-beam",
     {"beam.elements": 32, "integrator.scheme": "energy-momentum"}, 1000),
    ("piano-c4 energy-momentum N=25", "piano-c4", {"audio.duration": 1.0}, 1000),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5)
    args = ap.parse_args()
    print("| case | steps | C++ loop us/step | Python step(n) us/step | python / C++ |")
    print("|---|---:|---:|---:|---:|")
    for label, example, overrides, n in CASES:
        cfg = liebeam.load_config(liebeam.example(example), overrides=overrides)
        cpp, py = [], []
        for _ in range(args.reps):
            cpp.append(liebeam._cpp_loop_seconds(cfg, n))
            integ = liebeam.make_integrator(cfg)
            start = time.process_time()
            integ.step(n)
            py.append(time.process_time() - start)
        c, p = statistics.median(cpp), statistics.median(py)
        print(f"| {label} | {n} | {1e6 * c / n:.2f} | {1e6 * p / n:.2f} | {p / c:.3f} |")


if __name__ == "__main__":
    main()
