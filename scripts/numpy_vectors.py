#!/usr/bin/env python3
"""Writes tests/data/numpy_rng.json: numpy's own SeedSequence, PCG64 and Generator outputs.

The Rust port (src/rng) is checked against these numbers, not against a reading of numpy's
code. Run: python3 scripts/numpy_vectors.py  (needs numpy).
"""
import json
import os

import numpy as np

SEEDS = [0, 1, 3, 7, 42, 2**31 - 1, 2**32, 2**32 + 5, 12345678901234, 2**64 - 1]

# A mixed script of draws in the pattern BipedalWalker uses, so buffered 32-bit halves and
# 64-bit draws interleave as they do there.
SCRIPT = (
    [["uniform", -1.0, 1.0]] * 3
    + [["integers", 3, 5], ["integers", 5, 10], ["random"], ["integers", 1, 5]]
    + [["uniform", 0.0, 200.0], ["integers", 1, 3], ["integers", 4, 5], ["integers", 3, 5]]
    + [["integers", 0, 2**40], ["integers", 0, 2**32], ["integers", -7, 1000003]]
    + [["uniform", -5.0, 5.0], ["random"], ["integers", 5, 10]] * 4
)


def run_script(rng):
    out = []
    for op in SCRIPT:
        if op[0] == "uniform":
            out.append(float(rng.uniform(op[1], op[2])))
        elif op[0] == "random":
            out.append(float(rng.random()))
        else:
            out.append(int(rng.integers(op[1], op[2])))
    return out


def main():
    cases = []
    for seed in SEEDS:
        ss = np.random.SeedSequence(seed)
        bit = np.random.PCG64(np.random.SeedSequence(seed))
        raw = [int(x) for x in bit.random_raw(8)]
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))
        cases.append(
            {
                "seed": seed,
                "state_u32": [int(x) for x in ss.generate_state(8, np.uint32)],
                "state_u64": [int(x) for x in ss.generate_state(4, np.uint64)],
                "raw_u64": raw,
                "script": run_script(rng),
                # reset(seed=None) continues the stream: 50 more uniforms after the script.
                "continued": [float(rng.uniform(-1, 1)) for _ in range(50)],
            }
        )
    pairs = []
    for words in ([3, 0], [3, 1], [2**40, 9]):
        ss = np.random.SeedSequence(words)
        pairs.append({"entropy": words, "state_u32": [int(x) for x in ss.generate_state(8, np.uint32)]})
    data = {
        "numpy": np.__version__,
        "script": SCRIPT,
        "cases": cases,
        "sequence_entropy": pairs,
    }
    path = os.path.join(os.path.dirname(__file__), "..", "tests", "data", "numpy_rng.json")
    with open(path, "w") as f:
        json.dump(data, f, indent=None, separators=(",", ":"))
        f.write("\n")
    print(f"wrote {os.path.normpath(path)} (numpy {np.__version__})")


if __name__ == "__main__":
    main()
