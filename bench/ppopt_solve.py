#!/usr/bin/env python3
"""Solves one condensed mpQP (from `mpcgen export-mpqp`) with PPOPT and prints
one JSON line: algorithm, seconds, regions. Usage: ppopt_solve.py MPQP.json ALGORITHM"""
import json
import sys
import time

import numpy as np
from ppopt.mpqp_program import MPQP_Program
from ppopt.mp_solvers.solve_mpqp import mpqp_algorithm, solve_mpqp

data = json.load(open(sys.argv[1]))
algorithm = sys.argv[2]
h = np.array(data["h"], dtype=float)
f = np.array(data["f"], dtype=float)
c = np.array(data["c"], dtype=float).reshape(-1, 1)
g = np.array(data["g"], dtype=float)
w = np.array(data["w"], dtype=float).reshape(-1, 1)
s = np.array(data["s"], dtype=float)
lo, hi = np.array(data["theta_min"]), np.array(data["theta_max"])
nt = len(lo)
# PPOPT: min ½xᵀQx + θᵀHᵀx + cᵀx  s.t.  Ax ≤ b + Fθ,  A_t θ ≤ b_t.
a_t = np.vstack([np.eye(nt), -np.eye(nt)])
b_t = np.concatenate([hi, -lo]).reshape(-1, 1)
start = time.perf_counter()
prog = MPQP_Program(g, w, c, f, h, a_t, b_t, s)
sol = solve_mpqp(prog, mpqp_algorithm[algorithm])
seconds = time.perf_counter() - start
print(json.dumps({"algorithm": algorithm, "seconds": seconds, "regions": len(sol.critical_regions)}))
