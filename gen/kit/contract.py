"""The facts the generator, the generated C and the Python side share, each stated once here.

The manifest carries them into every generated folder (``formulations``, ``error_codes``,
``numerics``), the header template renders its macros from the manifest, and the Python
modules import them from here. Standard library only: ``import hybridgen`` stays light.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Formulation:
    """One formulation of the position part: C macro ``<PREFIX>_<name>`` = ``value``, and
    ``label``, the name the Python API and the command line accept."""

    name: str
    value: int
    label: str
    meaning: str


ORIGINAL = Formulation(
    "ORIGINAL",
    0,
    "original",
    "Raibert-Craig, theta_es = J^-1 S xe (eq. 4; J^+ S xe if J is not square); " "can violate eq. 13",
)
MIN_NORM = Formulation(
    "MIN_NORM", 1, "min_norm", "minimum norm, theta_es = (S J)^+ xe (eq. 12); always satisfies eq. 13"
)
DAMPED = Formulation(
    "DAMPED", 2, "damped", "damped least squares on the selected rows; satisfies eq. 13, bounded torque"
)
FORMULATIONS = (ORIGINAL, MIN_NORM, DAMPED)
LABELS = tuple(f.label for f in FORMULATIONS)


def formulation(label: str) -> Formulation:
    """The formulation called ``label`` ("min_norm")."""
    for f in FORMULATIONS:
        if f.label == label:
            return f
    raise ValueError(f"formulation must be one of {sorted(LABELS)}, got {label!r}")


# The arguments (and hybridgen.Controller settings) that take one number for every entry, as the
# command line's --kp, --kv and --kf take one value for every joint or task row: the gains and
# the per-row limits of the controller. Every other array is data (q, f, S, Ke, ...) and needs
# all its entries. The Python side only: the manifest and the C do not depend on it.
BROADCAST = ("kp", "kv", "kf", "kd", "ki", "kr", "kn", "z_max", "dtau_max")


def names(formulations) -> str:
    """ "ORIGINAL, MIN_NORM or DAMPED"."""
    listed = [f.name for f in formulations]
    return ", ".join(listed[:-1]) + " or " + listed[-1]


# name (C macro <PREFIX>_<name>), value, meaning.
ERROR_CODES = [
    ("OK", 0, "success; every output is finite"),
    ("ERR_NULL", -1, "a pointer argument is NULL"),
    ("ERR_NONFINITE", -2, "an input is NaN or infinite, or a result overflowed"),
    ("ERR_BAD_FORMULATION", -3, f"formulation is not {names(FORMULATIONS)}"),
    ("ERR_BAD_SELECTION", -4, "S is not symmetric idempotent within SELECTION_TOL"),
    ("ERR_SINGULAR", -5, "ORIGINAL with a rank-deficient square J, or a singular inertia M"),
    ("ERR_NO_CONVERGENCE", -6, "the Jacobi SVD or the QR eigenvalue iteration hit its iteration cap"),
    (
        "ERR_BAD_CONFIG",
        -7,
        "a configuration value out of range: a period <= 0, a delay not 0 or 1, a negative gain or "
        "filter time, a bad clamp or saturate flag; or a controller never initialized successfully",
    ),
]

# Numerical settings of the library, per real type; each is documented in the header.
_CAPS = {
    # Jacobi SVD: at most this many sweeps.
    "svd_max_sweeps": 60,
    # Francis QR: at most qr_iterations_per_row * max(10, n) iterations for an n x n matrix
    # (LAPACK's budget).
    "qr_iterations_per_row": 30,
    # Balancing before the QR iteration: at most balance_max_passes passes over the rows, each
    # row scaled by at most balance_max_scalings powers of 2 per pass.
    "balance_max_passes": 16,
    "balance_max_scalings": 64,
}
NUMERICS = {
    "double": {
        "eps": 2.220446049250313e-16,
        # Singular values <= rank_rtol * sigma_max count as zero in every pseudoinverse.
        "rank_rtol": 1e-10,
        # The QR fast path of the projection maps is taken when a bound on the condition
        # number of the selected rows is <= qr_cond_max; 0.01 / rank_rtol keeps it a factor 100
        # inside the region where the SVD keeps every singular value.
        "qr_cond_max": 1e8,
        # S must satisfy max|S - S'| <= tol and max|S S - S| <= tol.
        "selection_tol": 1e-9,
        # A Cholesky pivot <= pivot_rtol * max(diag M) makes M singular.
        "pivot_rtol": 1e-12,
        # Verdict on eq. 13: violated only if lo < -condition_tol or hi > 1 + condition_tol.
        "condition_tol": 1e-9,
        **_CAPS,
    },
    "float": {
        "eps": 1.1920928955078125e-07,
        "rank_rtol": 1e-5,
        "qr_cond_max": 1e3,
        "selection_tol": 1e-5,
        "pivot_rtol": 1e-6,
        "condition_tol": 1e-4,
        **_CAPS,
    },
}


def manifest_entries(real: str) -> dict:
    """The manifest's ``formulations``, ``error_codes`` and ``numerics`` for ``real``."""
    return {
        "formulations": [asdict(f) for f in FORMULATIONS],
        "error_codes": [{"name": n, "value": v, "meaning": m} for n, v, m in ERROR_CODES],
        "numerics": dict(NUMERICS[real]),
    }
