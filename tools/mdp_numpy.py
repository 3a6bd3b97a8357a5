#!/usr/bin/env python3
"""Sparse value iteration over a robel automaton file with numpy and scipy:
the baseline of `robel bench mdp`.

    mdp_numpy.py FILE [--discount G] [--tolerance T] [--max-sweeps N]

The same problem as `robel mdp solve`: V(g) = 0 on the file's goals;
elsewhere V(s) = min(F, min_a sum_s' P(s'|s,a) (C(a,s,s') + G V(s'))), a
failure terminal with value F, an arrival terminal with value 0, a state
where nothing was tried F. Synchronous (Jacobi) sweeps from V = 0, one
sparse matrix-vector product per sweep for all the (state, modality) pairs,
until the largest change is below the tolerance.

Prints one JSON line: load_s (json.load), build_s (the sparse matrix),
solve_s (the sweeps alone), sweeps, converged, values_sum, max_value.
Exit status 3 when numpy or scipy is missing.
"""

import argparse
import json
import sys
import time

try:
    import numpy as np
    import scipy.sparse as sp
except ImportError as e:  # the bench reports the row as skipped
    print(f"numpy/scipy missing: {e}", file=sys.stderr)
    sys.exit(3)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--discount", type=float, default=1.0)
    ap.add_argument("--tolerance", type=float, default=1e-9)
    ap.add_argument("--max-sweeps", type=int, default=100_000)
    args = ap.parse_args()
    gamma = args.discount

    t0 = time.perf_counter()
    with open(args.file) as f:
        d = json.load(f)
    t1 = time.perf_counter()

    index = {k: i for i, k in enumerate(d["states"])}
    mods = {m: i for i, m in enumerate(d["modalities"])}
    n, m = len(index), len(mods)
    fail_cost = float(d["failure_cost"])
    tr = d["transitions"]
    k = len(tr)
    pair = np.empty(k, dtype=np.int64)
    to = np.empty(k, dtype=np.int64)  # -1 failure, -2 arrival
    count = np.empty(k, dtype=np.float64)
    cost = np.empty(k, dtype=np.float64)
    for j, t in enumerate(tr):
        pair[j] = index[t["from"]] * m + mods[t["modality"]]
        dest = t["to"]
        to[j] = index[dest] if dest is not None else (-2 if t.get("arrived", False) else -1)
        count[j] = t["count"]
        cost[j] = t["cost"]
    total = np.bincount(pair, weights=count, minlength=n * m)
    p = count / total[pair]
    constant = np.bincount(pair, weights=p * cost, minlength=n * m)
    constant += np.bincount(pair, weights=np.where(to == -1, gamma * p * fail_cost, 0.0), minlength=n * m)
    is_state = to >= 0
    P = sp.csr_matrix((gamma * p[is_state], (pair[is_state], to[is_state])), shape=(n * m, n))
    untried = total == 0
    goals = np.array([index[g] for g in d.get("goals", [])], dtype=np.int64)
    t2 = time.perf_counter()

    v = np.zeros(n)
    sweeps, converged = 0, False
    while sweeps < args.max_sweeps:
        sweeps += 1
        q = constant + P @ v
        q[untried] = np.inf
        new = np.minimum(fail_cost, q.reshape(n, m).min(axis=1))
        new[goals] = 0.0
        delta = np.max(np.abs(new - v))
        v = new
        if delta < args.tolerance:
            converged = True
            break
    t3 = time.perf_counter()
    print(json.dumps({
        "load_s": t1 - t0, "build_s": t2 - t1, "solve_s": t3 - t2, "sweeps": sweeps,
        "converged": converged, "values_sum": float(v.sum()), "max_value": float(v.max()),
    }))


if __name__ == "__main__":
    main()
