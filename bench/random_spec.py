#!/usr/bin/env python3
"""Writes a seeded random MPC spec (discrete model) for the solver benchmark.

Usage: random_spec.py N_STATES N_INPUTS HORIZON SEED OUT.json [BOX]
A is random with spectral radius 1.05 (mildly unstable, so constraints bind),
B random, Q = I, R = 0.1 I, |u| <= 1, |x| <= 10, region |x_i| <= BOX (default 2).
"""
import json
import random
import sys

import numpy as np

n, m, horizon, seed, out = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
BOX = float(sys.argv[6]) if len(sys.argv) > 6 else 2.0
rng = np.random.default_rng(seed)
a = rng.standard_normal((n, n))
a *= 1.05 / max(abs(np.linalg.eigvals(a)))
b = rng.standard_normal((n, m))
spec = {
    "format": 1,
    "name": f"random_{n}x{m}_n{horizon}_s{seed}",
    "model": {"discrete": {"a": a.round(6).tolist(), "b": b.round(6).tolist()}},
    "horizon": horizon,
    "weights": {"q": [1.0] * n, "r": [0.1] * m, "terminal": "lqr"},
    "constraints": {"u_min": [-1.0] * m, "u_max": [1.0] * m, "x_min": [-10.0] * n, "x_max": [10.0] * n},
    "region": {"x_min": [-BOX] * n, "x_max": [BOX] * n},
    "codegen": {"float": "f64"},
}
with open(out, "w") as f:
    json.dump(spec, f, indent=1)
