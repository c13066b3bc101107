"""Timings from Python: the numpy reference, CasADi's Function and map, ctypes calls, the batch
entry point."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from hybridgen.arm import armfile
from hybridgen.evidence import reference
from hybridgen.evidence.verify import sample_q
from hybridgen.library.loader import load
from hybridgen.symbolic import model


def python_level(folder: Path, arm: armfile.Arm, n: int = 2000, batch: int = 100_000) -> dict:
    """Per-call time from Python of the numpy reference, CasADi's Function and ctypes, and the
    throughput of the batch entry point against a Python loop of single calls."""
    import casadi as ca

    lib = load(folder)
    rng = np.random.default_rng(0)
    qs = sample_q(arm, rng, n)
    m = model.build(arm)
    jac = ca.Function("J", [m.q], [m.jacobian])

    def per_call(fn):
        start = time.perf_counter()
        for q in qs:
            fn(q)
        return (time.perf_counter() - start) / n * 1e9

    S, kp, kv = np.diag([0.0] + [1.0] * (arm.nt - 1)), np.full(arm.nq, 400.0), np.full(arm.nq, 40.0)
    many = sample_q(arm, rng, batch)
    start = time.perf_counter()
    lib.poles_batch(many, S, kp, kv, "min_norm")
    batch_ns = (time.perf_counter() - start) / batch * 1e9
    jac_map = jac.map(n)
    start = time.perf_counter()
    jac_map(qs.T)
    casadi_map_ns = (time.perf_counter() - start) / n * 1e9
    return {
        "jacobian_numpy_reference_ns": per_call(lambda q: reference.jacobian(arm, q)),
        "jacobian_casadi_function_ns": per_call(lambda q: jac(q)),
        "jacobian_casadi_map_ns": casadi_map_ns,
        "jacobian_ctypes_ns": per_call(lib.jacobian),
        "poles_ctypes_loop_ns": per_call(lambda q: lib.poles(q, S, kp, kv, "min_norm")),
        "poles_batch_ns": batch_ns,
        "batch_size": batch,
    }
