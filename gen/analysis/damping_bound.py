"""How often DAMPED's cheap proof misses, over the stability sweep's samples.

DAMPED takes MIN_NORM's QR path when the QR of the selected rows B proves sigma_min(B) >=
DAMPING_THRESHOLD: sigma_min >= 1 / |R^-1|_F = (sum_i sigma_i^-2)^(-1/2), less the runtime's
rounding margin (maps.c, singular_value_floor: the bound times 1 - gamma (2 kappa + 1), gamma =
8 MAXDIM MINDIM EPS, kappa = |B|_F |B^+|_F). The bound is at least sigma_min / sqrt(r) (r =
min(k, NQ) singular values), so a configuration with sigma_min above the threshold but within
that factor of it is not proven above it and takes the damped path, whose Jacobi SVD then finds
lambda = 0 and gives MIN_NORM's map anyway: the proof's miss, which costs time, not accuracy.

:func:`run` counts, with numpy's SVD of B on gen/analysis/stability.py's samples (the same
configurations for every 0/1 diagonal S but 0, split as ``hybridgen stability`` splits them),
the samples below the threshold, above it and proven, and above it but not proven (the misses).
``python -m hybridgen.analysis.damping_bound ARM.yaml [SAMPLES] [SEED]`` prints the table.
"""

from __future__ import annotations

import sys

import numpy as np

from ..arm.armfile import Arm, load
from ..evidence import reference as ref
from ..evidence.verify import sample_q
from ..kit import contract
from . import stability


def run(arm: Arm, samples: int, seed: int = 0, real: str = "float") -> dict:
    """{"rows": [{"selection", "below", "proven", "missed"} per S (fractions of its samples)],
    "below", "proven", "missed" (fractions of all), "evaluated"}; the margin and QR_COND_MAX of
    ``real``."""
    numerics = contract.NUMERICS[real]
    gamma = 8 * max(arm.nq, arm.nt) * min(arm.nq, arm.nt) * numerics["eps"]
    selections = stability.diagonal_selections(arm)
    per_selection = -(-samples // len(selections))
    qs = sample_q(arm, np.random.default_rng(seed), per_selection)
    J = np.array([ref.jacobian(arm, q) for q in qs])
    threshold = arm.damping.threshold
    rows, totals = [], np.zeros(3)
    for S in selections:
        s = np.linalg.svd(J[:, np.diag(S) == 1, :], compute_uv=False)
        bound = 1 / np.sqrt(np.sum(s**-2.0, axis=1))
        kappa = np.sqrt(np.sum(s**2, axis=1)) / bound
        proven = (bound * (1 - gamma * (2 * kappa + 1)) >= threshold) & (kappa <= numerics["qr_cond_max"])
        above = s.min(axis=1) >= threshold
        counts = np.array([np.sum(~above), np.sum(above & proven), np.sum(above & ~proven)])
        assert not np.any(proven & ~above)  # the bound never proves a configuration below it
        totals += counts
        below, good, missed = counts / len(qs)
        rows.append({"selection": stability.label(arm, S), "below": below, "proven": good, "missed": missed})
    below, good, missed = totals / (len(qs) * len(selections))
    return {
        "arm": arm.name,
        "real": real,
        "evaluated": len(qs) * len(selections),
        "seed": seed,
        "rows": rows,
        "below": below,
        "proven": good,
        "missed": missed,
    }


def table(result: dict) -> str:
    lines = [
        f"{result['arm']} ({result['real']} margin): {result['evaluated']} samples (seed {result['seed']})",
        "",
        "| selection | sigma_min < threshold | proven above | above, not proven (damped path needlessly) |",
        "|---|---:|---:|---:|",
    ]
    total = {"selection": "**all**", **{k: result[k] for k in ("below", "proven", "missed")}}
    for r in result["rows"] + [total]:
        lines.append(f"| {r['selection']} | {r['below']:.2%} | {r['proven']:.2%} | {r['missed']:.2%} |")
    return "\n".join(lines)


if __name__ == "__main__":
    arm_file = sys.argv[1]
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 100000
    seed = int(sys.argv[3]) if len(sys.argv) > 3 else 0
    print(table(run(load(arm_file), n, seed)))
