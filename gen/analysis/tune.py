"""`hybridgen tune`: the C controller's gains that maximize the worst-case stability margin of the
sampled-data loop (docs/tune.md).

The margin of a candidate is the largest pole radius of ``poles_sampled_batch`` (the loop at the
control period, with its delay; docs/contact.md, "The sampled-data loop") over a seeded sample of
configurations, every selection asked for, free space (Ke = 0) and a log grid of surface
stiffnesses along the force rows refined around the worst one. Lower is better; < 1 everywhere
is stable on the sample. Five parameters: a natural frequency w and a damping ratio zeta scale
each joint's effective inertia m_i = M_ii^alpha mbar^(1 - alpha) (kp_i = w^2 m_i,
kv_i = 2 zeta w m_i; M_ii the diagonal inertia at the middle of the joint limits, mbar their
geometric mean, alpha in [0, 1]: 1 inertia-scaled, 0 the same gains on every joint), and one
force gain kf and one force-direction damping kd for every task row. The search is scipy's
differential evolution (deferred updating, seeded: the same result serial or on threads), then a
bounded Nelder-Mead polish of the worst-case radius. With ``force_filter`` (--force-filter) a sixth
parameter, the time constant tau_f of the controller's first-order filter of the measured force.
"""

from __future__ import annotations

import itertools
import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from ..arm.armfile import Arm
from ..library.loader import Library

KIND = "tune"
ROTATIONAL = ("rx", "ry", "rz")
# Search bounds of the parameters (w's upper bound depends on the rate: w_max = 2 pi rate / 10).
W_MIN = 1.0  # rad/s
W_RATE_FRACTION = 0.1  # w_max = 2 pi (W_RATE_FRACTION rate)
ZETA = (0.2, 2.0)
ALPHA = (0.0, 1.0)  # 0: uniform joint gains, 1: proportional to M_ii
KF = (1e-3, 10.0)  # dimensionless
KD = (1e-2, 1e4)  # N s/m (N m s/rad on rotational rows)
NAMES = ("log10 w", "zeta", "log10 kf", "log10 kd", "alpha")
# --force-filter's sixth parameter, tau_f (s), searched in [TAU_F[0] T, TAU_F[1] T] (log): at T / 10 the
# filter's pole a = exp(-T / tau_f) = 4.5e-5, the filter as good as off (the search can choose no
# filter); at 100 T, a = 0.990 and the filter averages over 0.1 s at 1 kHz, its corner
# 1 / (2 pi 100 T) = 1.6 Hz: the order of the slowest position poles tune finds (0.6 Hz), so a force
# loop slower still would be slower than the position loop it acts beside.
FILTER_NAME = "log10 tau_f"
TAU_F = (0.1, 100.0)  # x the period T
# Differential evolution and the polish: how many candidates the search evaluates.
POPSIZE = 8  # x 5 parameters = 40 candidates per generation
MAXITER = 20
POLISH_EVALS = 120
PARETO_POINTS = 5
PARETO_EVALS = 40  # Nelder-Mead evaluations per fixed w
DRIFT_TOL = 1e-9  # |z - 1| of a free-space drift pole (exactly 1; the eigenvalues' error is ~1e-13)
BAD = 1e6  # the objective of a candidate whose C call failed somewhere (status != OK)
PENALTY = 10.0  # per unit of relative bandwidth shortfall: any shortfall outweighs any radius gain
MIN_SAMPLES, MAX_SAMPLES = 8, 4000
# Configurations x batch calls per candidate of the default sample: 113 configurations for the 2R
# arm's 30 calls (2 selections, 1e3:1e6), a search of about a minute here (docs/tune.md).
SAMPLE_WORK = 3400
POINTS_PER_DECADE = 3  # the search's stiffness grid; the evidence's is twice as fine
# sigma_min / sigma_max of J below which the report calls a worst case near a singularity
SINGULAR_RATIO = 0.05
REFINE = 2  # halvings of the log step around the worst stiffness, per selection


class TuneError(ValueError):
    """A request tune cannot search: a bad interval, selection, rate, delay or bandwidth."""


@dataclass
class Gains:
    kp: np.ndarray
    kv: np.ndarray
    kf: np.ndarray
    kd: np.ndarray
    tau_f: float = 0.0  # s, the force filter's time constant (0: off, the paper's)

    def as_lists(self) -> dict:
        return {k: [float(v) for v in getattr(self, k)] for k in ("kp", "kv", "kf", "kd")}


@dataclass
class Problem:
    """What a candidate is evaluated over."""

    arm: Arm
    lib: Library
    formulation: str
    period: float  # s
    delay: int
    selections: list[np.ndarray]  # 0/1 diagonals (1 = position-controlled)
    qs: np.ndarray  # configurations, one per row
    stiffness: tuple[float, float]  # N/m, the force rows' translational interval
    rotational: tuple[float, float]  # N m/rad, the rotational rows' interval
    points_per_decade: int = POINTS_PER_DECADE
    refine: int = REFINE
    bandwidth: float | None = None  # Hz, a lower bound on the slowest position pole's frequency
    w_step: float | None = None  # rad/s, the largest w of --step's effort constraint (step_limit)
    force_filter: bool = False  # --force-filter: tau_f searched too (FILTER_NAME), else 0 (off)
    q_ref: np.ndarray = field(default=None)  # where M_ii is taken
    m_diag: np.ndarray = field(default=None)

    def __post_init__(self):
        if self.q_ref is None:
            self.q_ref = middle_of_limits(self.arm)
        if self.m_diag is None:
            self.m_diag = np.diag(self.lib.inertia(self.q_ref)).copy()

    @property
    def w_bounds(self) -> tuple[float, float]:
        """w's search interval: [W_MIN, the rate's bound], its top lowered to --step's w_step
        (kp grows with w only, so the effort constraint at every alpha is w <= w_step). A w_step below
        W_MIN leaves the interval as it is: nothing in it meets the step (run fixes w at W_MIN)."""
        hi = 2 * math.pi * W_RATE_FRACTION / self.period
        if self.w_step is not None and self.w_step > W_MIN:
            hi = min(hi, self.w_step)
        return W_MIN, hi

    def grid(self) -> np.ndarray:
        """The log grid over the stiffness interval: POINTS_PER_DECADE a decade, both ends in."""
        lo, hi = self.stiffness
        if hi == lo:
            return np.array([lo])
        n = max(2, int(math.ceil(self.points_per_decade * math.log10(hi / lo))) + 1)
        return np.geomspace(lo, hi, n)

    def spring(self, S: np.ndarray, k: float) -> np.ndarray:
        """Ke for translational stiffness k: along the force rows (1 - S), k on x/y/z rows, the
        rotational interval's value at the same relative log position on rx/ry/rz rows."""
        lo, hi = self.stiffness
        rlo, rhi = self.rotational
        t = 0.0 if hi == lo or k == 0 else math.log(k / lo) / math.log(hi / lo)
        k_rot = 0.0 if k == 0 else rlo * (rhi / rlo) ** t
        values = [k_rot if row in ROTATIONAL else k for row in self.arm.task]
        return np.diag((1.0 - S) * np.array(values))


def middle_of_limits(arm: Arm) -> np.ndarray:
    """The stated configuration of M_ii: the middle of each joint's limits (0 if unlimited)."""
    return np.array([0.5 * (j.limits[0] + j.limits[1]) if j.limits else 0.0 for j in arm.joints])


def mean_inertia(m_diag: np.ndarray) -> float:
    """mbar: the geometric mean of the M_ii, the one inertia every m_i(alpha) interpolates to. The
    geometric mean because then prod m_i(alpha) = prod M_ii for every alpha (log m_i is linear in
    alpha through log mbar): moving alpha redistributes the gains between the joints without
    changing their overall scale, so a w means about the same at every alpha."""
    return float(np.exp(np.mean(np.log(m_diag))))


def effective_inertia(m_diag: np.ndarray, alpha: float) -> np.ndarray:
    """m_i = M_ii^alpha mbar^(1 - alpha): M_ii itself at alpha = 1 (x^1 and x^0 are exact in IEEE
    pow, so today's inertia-scaled gains to the bit), mbar on every joint at alpha = 0."""
    return m_diag**alpha * mean_inertia(m_diag) ** (1.0 - alpha)


def names(problem: Problem) -> tuple[str, ...]:
    """The search's parameters: NAMES, and FILTER_NAME with --force-filter."""
    return NAMES + ((FILTER_NAME,) if problem.force_filter else ())


def gains_of(problem: Problem, x) -> Gains:
    """The parameters (log10 w, zeta, log10 kf, log10 kd, alpha[, log10 tau_f]) -> the C
    controller's gains."""
    w, zeta, kf, kd = 10.0 ** x[0], x[1], 10.0 ** x[2], 10.0 ** x[3]
    m, nt = effective_inertia(problem.m_diag, x[4]), problem.arm.nt
    tau_f = 10.0 ** x[5] if problem.force_filter else 0.0
    return Gains(w * w * m, 2 * zeta * w * m, np.full(nt, kf), np.full(nt, kd), tau_f)


def tau_f_bounds(problem: Problem) -> tuple[float, float]:
    """tau_f's search interval (s): TAU_F times the period."""
    return TAU_F[0] * problem.period, TAU_F[1] * problem.period


def bounds(problem: Problem) -> list[tuple[float, float]]:
    w_lo, w_hi = problem.w_bounds
    filter_bounds = [tuple(math.log10(t) for t in tau_f_bounds(problem))] if problem.force_filter else []
    return [
        (math.log10(w_lo), math.log10(w_hi)),
        ZETA,
        (math.log10(KF[0]), math.log10(KF[1])),
        (math.log10(KD[0]), math.log10(KD[1])),
        ALPHA,
        *filter_bounds,
    ]


def selection_label(arm: Arm, S: np.ndarray) -> str:
    """'y:x' = position rows y, force rows x (the --selection syntax)."""
    pos = ",".join(r for r, s in zip(arm.task, S) if s)
    force = ",".join(r for r, s in zip(arm.task, S) if not s)
    return f"{pos}:{force}"


def default_selections(arm: Arm) -> list[np.ndarray]:
    """Every 0/1 diagonal of the task rows with at least one position and one force row."""
    return [
        np.array(bits, float)
        for bits in itertools.product((1, 0), repeat=arm.nt)
        if any(bits) and not all(bits)
    ]


def parse_selections(texts: list[str] | None, arm: Arm) -> list[np.ndarray]:
    """--selection POS:FORCE (rows comma-separated; FORCE may be left out: every other row), the
    option repeated or the selections separated by ';'. Each selection puts every task row on
    exactly one side, with at least one row on each."""
    if not texts:
        return default_selections(arm)
    out = []
    for item in (s.strip() for text in texts for s in text.split(";")):
        pos_text, _, force_text = item.partition(":")
        pos = [r.strip() for r in pos_text.split(",") if r.strip()]
        force = [r.strip() for r in force_text.split(",") if r.strip()]
        where = f"--selection {item!r}"
        unknown = [r for r in pos + force if r not in arm.task]
        if unknown:
            raise TuneError(f"{where}: {unknown[0]!r} is not a task row of {arm.name} ({','.join(arm.task)})")
        both = sorted(set(pos) & set(force))
        if both:
            raise TuneError(f"{where}: {both[0]} is both position- and force-controlled")
        if len(set(pos)) != len(pos) or len(set(force)) != len(force):
            raise TuneError(f"{where}: a row is named twice")
        if force_text.strip() and sorted(pos + force) != sorted(arm.task):
            missing = [r for r in arm.task if r not in pos + force]
            raise TuneError(f"{where}: {missing[0]} is on neither side (name every row, or leave FORCE out)")
        S = np.array([1.0 if r in pos else 0.0 for r in arm.task])
        if not S.any():
            raise TuneError(f"{where}: no position-controlled row (POS:FORCE, e.g. y:x)")
        if S.all():
            raise TuneError(f"{where}: no force-controlled row, nothing touches the surface (e.g. y:x)")
        out.append(S)
    return out


def _radii(problem: Problem, gains: Gains, S: np.ndarray, k: float):
    """Radius per configuration at one (S, k); a failed C entry counts as BAD. In free space
    (k = 0) the poles within DRIFT_TOL of z = 1 are not counted: with kd > 0 a force row is a
    free mass under damping, its position a pure integrator (z = 1 exactly), which nothing in the
    law holds; any other pole, however close to 1, is."""
    lib = problem.lib
    re, im, n_poles, _, radius, status = lib.poles_sampled_batch(
        problem.qs,
        np.diag(S),
        gains.kp,
        gains.kv,
        gains.kf,
        problem.spring(S, k),
        problem.formulation,
        problem.period,
        problem.delay,
        kd=gains.kd,
        tau_f=gains.tau_f,
    )
    radius = np.asarray(radius, float)
    if k == 0:
        z = np.asarray(re, float) + 1j * np.asarray(im, float)
        used = np.arange(z.shape[1])[None, :] < np.asarray(n_poles)[:, None]
        counted = used & (np.abs(z - 1.0) > DRIFT_TOL)
        radius = np.where(counted, np.abs(z), 0.0).max(axis=1)
    return np.where((status == 0) & np.isfinite(radius), radius, BAD)


def bandwidth_of(problem: Problem, gains: Gains) -> dict:
    """The slowest position-controlled pole over the sample: min over selections, configurations
    and the n_poles poles z of the free-space loop (Ke = 0, kd = 0: only the position rows act)
    of |ln z| / (2 pi T), in Hz; where it is. Without the force filter too (tau_f = 0): it acts on
    the force rows only, and its own pole a = exp(-T / tau_f) is no position pole."""
    best = {"hz": math.inf, "selection": None, "q": None}
    zero = np.zeros(problem.arm.nt)
    for S in problem.selections:
        re, im, n_poles, _, _, status = problem.lib.poles_sampled_batch(
            problem.qs,
            np.diag(S),
            gains.kp,
            gains.kv,
            gains.kf,
            np.zeros((problem.arm.nt, problem.arm.nt)),
            problem.formulation,
            problem.period,
            problem.delay,
            kd=zero,
        )
        z = np.asarray(re, float) + 1j * np.asarray(im, float)
        used = np.arange(z.shape[1])[None, :] < np.asarray(n_poles)[:, None]
        with np.errstate(divide="ignore"):
            freq = np.abs(np.log(np.where(used, z, 1.0 + 0j))) / (2 * math.pi * problem.period)
        freq = np.where(used, freq, math.inf)
        freq[status != 0] = 0.0
        slowest = freq.min(axis=1)
        i = int(np.argmin(slowest))
        if slowest[i] < best["hz"]:
            best = {"hz": float(slowest[i]), "selection": S, "q": problem.qs[i]}
    return best


def evaluate(problem: Problem, gains: Gains, per_configuration: bool = False) -> dict:
    """The worst radius over (selection, configuration, free space and the refined stiffness
    grid), where it is, and (``per_configuration``) each configuration's worst."""
    worst = {"radius": -math.inf, "selection": None, "q": None, "k": None}
    per_q = np.full(len(problem.qs), -math.inf)
    grid = problem.grid()
    failed = 0
    evaluated = 0
    for S in problem.selections:
        seen: dict[float, np.ndarray] = {}

        def at(k):
            nonlocal failed, evaluated
            if k not in seen:
                seen[k] = _radii(problem, gains, S, k)
                failed += int(np.sum(seen[k] >= BAD))
                evaluated += len(problem.qs)
            return seen[k]

        at(0.0)
        for k in grid:
            at(float(k))
        # Refine around the worst stiffness: the geometric midpoints to its neighbours, REFINE times.
        ks = [float(k) for k in grid]
        for _ in range(problem.refine if len(ks) > 1 else 0):
            ks = sorted(seen.keys() - {0.0})
            i = int(np.argmax([seen[k].max() for k in ks]))
            for j in (i - 1, i + 1):
                if 0 <= j < len(ks):
                    at(math.sqrt(ks[i] * ks[j]))
        for k, r in seen.items():
            per_q = np.maximum(per_q, r)
            i = int(np.argmax(r))
            if r[i] > worst["radius"]:
                worst = {"radius": float(r[i]), "selection": S, "q": problem.qs[i], "k": k}
    worst["failed"] = failed
    worst["evaluated"] = evaluated
    if per_configuration:
        worst["per_configuration"] = per_q
    return worst


def objective(problem: Problem, x) -> float:
    """The search's objective: the worst radius, plus PENALTY x the relative shortfall of the
    bandwidth when --bandwidth is given."""
    gains = gains_of(problem, x)
    value = min(evaluate(problem, gains)["radius"], BAD)
    if problem.bandwidth:
        reached = bandwidth_of(problem, gains)["hz"]
        value += PENALTY * max(0.0, 1.0 - reached / problem.bandwidth)
    return value


def _efforts(arm: Arm) -> np.ndarray:
    """Each joint's effort limit (N m, N); inf for a joint the arm file gives none."""
    return np.array([np.inf if j.effort is None else j.effort for j in arm.joints])


def _step_errors(problem: Problem, step: float):
    """(q, S, row, |theta_es|, |g(q)|, failure) for a step of ``step`` on each position row r,
    xe = step e_r, at each configuration and selection: theta_es = joint_error(q, S, xe) (the
    formulation's map; inf, with the status's name as failure, where it fails)."""
    from ..library.loader import HybridgenError

    lib = problem.lib
    for q in problem.qs:
        g = np.abs(lib.gravity(q))
        for S in problem.selections:
            for r in np.flatnonzero(S):
                xe = np.zeros(problem.arm.nt)
                xe[r] = step
                try:
                    yield q, S, r, np.abs(lib.joint_error(q, np.diag(S), xe, problem.formulation)), g, None
                except HybridgenError as exc:
                    yield q, S, r, np.full(problem.arm.nq, np.inf), g, exc.name


def step_limit(problem: Problem, step: float) -> dict:
    """--step: the largest w for which the position part of a task-space step of ``step`` (m on
    x/y/z rows, rad on rx/ry/rz) on any one position row stays within the effort limits over the
    sample, the selections and every alpha in [0, 1]: |kp_i theta_es,i| + |g_i(q)| <= effort_i
    for every joint with a limit, kp_i = w^2 m_i(alpha), i.e.
    w^2 <= (effort_i - |g_i(q)|) / (m_i(alpha) |theta_es,i|). Each m_i(alpha) is monotone in alpha
    (mbar (M_ii / mbar)^alpha), so the least bound over alpha is at alpha = 0 or 1: the smaller of
    the two, with the alpha it is at and where (0: gravity alone reaches a limit there, or
    joint_error failed)."""
    ends = [_step_limit_at(problem, step, alpha) for alpha in ALPHA]
    return min(ends, key=lambda end: end["w"])


def _step_limit_at(problem: Problem, step: float, alpha: float) -> dict:
    """:func:`step_limit` at one alpha."""
    effort = _efforts(problem.arm)
    m = effective_inertia(problem.m_diag, alpha)
    worst = {
        "w": math.inf,
        "alpha": alpha,
        "q": None,
        "selection": None,
        "row": None,
        "joint": None,
        "why": None,
    }
    for q, S, r, theta, g, failed in _step_errors(problem, step):
        headroom = effort - g
        with np.errstate(divide="ignore", invalid="ignore"):
            w2 = np.where(np.isinf(effort), np.inf, headroom / (m * theta))
        w2 = np.where(np.isnan(w2), np.inf, w2)  # 0 / 0: a joint the step does not move, no gravity
        i = int(np.argmin(w2))
        w = math.sqrt(max(float(w2[i]), 0.0))
        if w < worst["w"]:
            why = f"joint_error fails ({failed})" if failed else "the step's torque"
            why = "gravity alone reaches the effort limit" if headroom[i] <= 0 else why
            worst = {
                "w": w,
                "alpha": alpha,
                "q": q,
                "selection": S,
                "row": problem.arm.task[r],
                "joint": i,
                "why": why,
            }
    return worst


def step_use(problem: Problem, gains: Gains, step: float) -> float:
    """The largest (|kp_i theta_es,i| + |g_i|) / effort_i of a step on one position row over the
    sample, the selections and the joints with a limit: <= 1 meets --step (inf: joint_error fails)."""
    effort = _efforts(problem.arm)
    use = 0.0
    for _, _, _, theta, g, failed in _step_errors(problem, step):
        if failed:
            return math.inf
        use = max(use, float(np.max((gains.kp * theta + g) / effort)))
    return use


def calls_per_candidate(problem: Problem) -> int:
    """Batch calls one candidate costs: free space, the grid, the refinement (at most 2 a
    halving), and the bandwidth's free-space call, per selection."""
    n = 1 + len(problem.grid()) + (2 * problem.refine if len(problem.grid()) > 1 else 0)
    return len(problem.selections) * (n + (1 if problem.bandwidth else 0))


def planned_evaluations(fixed: dict | None = None, pareto: bool = True, parameters: int = len(NAMES)) -> int:
    """Candidate evaluations the search plans for ``parameters`` (len of :func:`names`): DE's
    generations, the polish, the Pareto table's PARETO_POINTS w and the optimum's own (Nelder-Mead
    may end a step past its budget: a few more)."""
    d = parameters - len(fixed or {})
    total = POPSIZE * d * (MAXITER + 1) + POLISH_EVALS
    return total + ((PARETO_POINTS + 1) * PARETO_EVALS if pareto else 0)


def measure_cost(problem: Problem, probe: int = 64) -> tuple[float, float, float]:
    """The measured cost: seconds per configuration of one batch call (the stiffest surface), and
    one whole candidate evaluation (every call of :func:`evaluate`, the bandwidth's if asked, and
    the Python around them) as c0 + c1 n seconds for n configurations, from ``probe`` and
    ``probe / 4`` configurations of the sample (the fixed part c0 is the calls' overhead, which
    dominates small samples). At the middle of the parameter bounds; the shortest of three each
    (the machine is shared: other loads only add)."""
    x = [float(np.mean(b)) for b in bounds(problem)]
    sizes = (max(1, probe // 4), probe)
    call, candidate = [], {n: [] for n in sizes}
    for n in sizes:
        small = Problem(**{**problem.__dict__, "qs": problem.qs[:n]})
        gains = gains_of(small, x)
        objective(small, x)  # warm up
        for _ in range(3):
            start = time.perf_counter()
            objective(small, x)
            candidate[n].append(time.perf_counter() - start)
            if n == probe:
                start = time.perf_counter()
                _radii(small, gains, problem.selections[0], problem.stiffness[1])
                call.append(time.perf_counter() - start)
    (n0, t0), (n1, t1) = ((n, min(candidate[n])) for n in sizes)
    c1 = max((t1 - t0) / (n1 - n0), 1e-12) if n1 > n0 else t1 / n1
    return min(call) / probe, max(t1 - c1 * n1, 0.0), c1


def candidate_seconds(c0: float, c1: float, n: int) -> float:
    return c0 + c1 * n


def default_samples(calls: int) -> int:
    """The search's configurations without --samples: SAMPLE_WORK batch-call configurations per
    candidate, i.e. SAMPLE_WORK / calls, clamped to [MIN_SAMPLES, MAX_SAMPLES]. A count, not a
    timing, so that the same arguments and seed give the same gains on every machine and load."""
    return int(min(max(SAMPLE_WORK // calls, MIN_SAMPLES), MAX_SAMPLES))


def search(
    problem: Problem,
    seed: int,
    workers: int = 1,
    fixed: dict | None = None,
    pareto: bool = True,
    show=None,
) -> dict:
    """Differential evolution over the free parameters (``fixed``: name -> value of the others in
    the parameter space, e.g. {"log10 kf": 0.0, "log10 kd": -2.0}), then Nelder-Mead; without
    a bandwidth, the Pareto table over fixed w and its knee."""
    from scipy.optimize import differential_evolution, minimize

    fixed = dict(fixed or {})
    full_bounds = bounds(problem)
    free = [i for i, name in enumerate(names(problem)) if name not in fixed]

    def full(y, template=None):
        x = list(template) if template is not None else [fixed.get(n, 0.0) for n in names(problem)]
        for i, v in zip(free, y):
            x[i] = float(v)
        return x

    evaluations = [0]

    def f(y):
        evaluations[0] += 1
        return objective(problem, full(y))

    started = time.perf_counter()
    generation = [0]

    def progress(intermediate_result=None):
        generation[0] += 1
        if show is not None:
            show(
                "tune: differential evolution", generation[0] / MAXITER, f"best {intermediate_result.fun:.6f}"
            )

    with ThreadPoolExecutor(max_workers=workers) as pool:
        de = differential_evolution(
            f,
            [full_bounds[i] for i in free],
            popsize=POPSIZE,
            maxiter=MAXITER,
            updating="deferred",
            workers=pool.map if workers > 1 else 1,
            rng=np.random.default_rng(seed),
            polish=False,
            init="latinhypercube",
            tol=0.0,  # every generation: the radii of a converging population differ by ~1e-4
            atol=0.0,  # of ~1, so DE's relative test would stop it after a few
            callback=progress,
        )
    if show is not None:
        show("tune: differential evolution", 1.0, f"best {de.fun:.6f}")
    fb = [full_bounds[i] for i in free]
    nm = minimize(
        f,
        de.x,
        method="Nelder-Mead",
        bounds=fb,
        options={"maxfev": POLISH_EVALS, "xatol": 1e-4, "fatol": 1e-7, "initial_simplex": _simplex(de.x, fb)},
    )
    best_y, best_f = (nm.x, float(nm.fun)) if nm.fun <= de.fun else (de.x, float(de.fun))
    if show is not None:
        show("tune: polish (Nelder-Mead)", 1.0, f"best {best_f:.6f}")
    x = full(best_y)
    result = {
        "x": x,
        "objective": best_f,
        "de_objective": float(de.fun),
        "de_generations": int(de.nit),
        "evaluations": evaluations[0],
        "pareto": [],
        "knee": None,
    }
    if pareto and not problem.bandwidth and "log10 w" not in fixed:
        result["pareto"], result["knee"] = pareto_table(problem, x, show)
        result["evaluations"] += sum(r["nfev"] for r in result["pareto"])
        knee = result["pareto"][result["knee"]]
        result["x"], result["objective"] = knee["x"], knee["radius"]
    result["seconds"] = time.perf_counter() - started
    return result


def _simplex(y, fb):
    """A Nelder-Mead start simplex of 5 % of each bound's width, inside the bounds."""
    y = np.asarray(y, float)
    points = [y]
    for i, (lo, hi) in enumerate(fb):
        p = y.copy()
        step = 0.05 * (hi - lo)
        p[i] = p[i] + step if p[i] + step <= hi else p[i] - step
        points.append(p)
    return np.array(points)


def pareto_table(problem: Problem, x_best, show=None) -> tuple[list[dict], int]:
    """The best worst-case radius at PARETO_POINTS fixed w (log-spaced over the bounds, and the
    optimum's w), zeta, kf, kd, alpha (tau_f) polished by Nelder-Mead from the optimum's; the knee:
    the largest w whose stability margin 1 - radius is at least half the best margin of the table."""
    from scipy.optimize import minimize

    b = bounds(problem)
    ws = sorted(set(np.round(np.linspace(b[0][0], b[0][1], PARETO_POINTS), 12)) | {round(x_best[0], 12)})
    rows = []
    for n, lw in enumerate(ws):

        def f(y, lw=lw):
            return objective(problem, [lw, *y])

        y0 = np.asarray(x_best[1:], float)
        nm = minimize(
            f,
            y0,
            method="Nelder-Mead",
            bounds=b[1:],
            options={"maxfev": PARETO_EVALS, "initial_simplex": _simplex(y0, b[1:])},
        )
        x = [float(lw), *map(float, nm.x)]
        gains = gains_of(problem, x)
        rows.append(
            {
                "nfev": int(nm.nfev),
                "w": 10.0**lw,
                "x": x,
                "radius": float(nm.fun),
                "bandwidth_hz": bandwidth_of(problem, gains)["hz"],
            }
        )
        if show is not None:
            show("tune: Pareto table", (n + 1) / len(ws), f"w = {10.0**lw:.3g} rad/s: {nm.fun:.6f}")
    margins = [1.0 - r["radius"] for r in rows]
    best = max(margins)
    if best <= 0:
        return rows, int(np.argmin([r["radius"] for r in rows]))
    knee = max(i for i, m in enumerate(margins) if m >= 0.5 * best)
    return rows, knee


def defaults(arm: Arm) -> tuple[str, Gains]:
    """The project's gains the tuned ones are compared with: the paper's Kp, Kv for its 2R arm,
    `stability`'s 400 / 40 otherwise; kf = 1 (the contact tables'), kd = 0 (the paper's)."""
    from . import stability
    from .paper import ARM, KP, KV

    if arm.name == ARM:
        return "the paper's gains (Kp = 2500, 400; Kv = 300, 30; kf = 1; kd = 0)", Gains(
            KP.copy(), KV.copy(), np.ones(arm.nt), np.zeros(arm.nt)
        )
    return (
        f"hybridgen stability's defaults (kp = {stability.KP:g}, kv = {stability.KV:g}; kf = 1; kd = 0)",
        Gains(
            np.full(arm.nq, stability.KP), np.full(arm.nq, stability.KV), np.ones(arm.nt), np.zeros(arm.nt)
        ),
    )


def sample(arm: Arm, n: int, seed: int, stream: int, box: dict | None = None, at=None) -> np.ndarray:
    """``n`` configurations, uniform within the joint limits (unlimited revolute joints in
    [-pi, pi], prismatic in [-0.5, 0.5] m), from the random stream (seed, stream): stream 0 is
    the search's, 1 the evidence's (independent streams of numpy's SeedSequence). With ``box``
    (joint -> (lo, hi)) only the boxed joints are sampled, the others held at ``at``."""
    from ..evidence.verify import sample_q

    rng = np.random.default_rng([seed, stream])
    if not box:
        return sample_q(arm, rng, n)
    qs = np.tile(np.asarray(at, float), (n, 1))
    for j in sorted(box):
        qs[:, j] = rng.uniform(box[j][0], box[j][1], n)
    return qs


def read_configurations(path, arm: Arm) -> np.ndarray:
    """--configurations: a .npy array or a CSV file (comma-separated numbers, '#' comments, no
    header) of one configuration per row, NQ columns, rad or m; every value finite and within
    its joint's limits (a row outside is refused naming its row, 1-based, and joint)."""
    from pathlib import Path

    path = Path(path)
    where = f"--configurations {path}"
    try:
        if path.suffix == ".npy":
            qs = np.load(path, allow_pickle=False)
        else:
            qs = np.loadtxt(path, delimiter=",", ndmin=2)
    except (OSError, ValueError) as exc:
        raise TuneError(f"{where}: cannot read it ({str(exc).splitlines()[0]})") from None
    if qs.ndim != 2 or qs.shape[1] != arm.nq or len(qs) == 0 or not np.issubdtype(qs.dtype, np.number):
        raise TuneError(
            f"{where}: expected rows of {arm.nq} numbers (one configuration a row), got shape {qs.shape}"
        )
    qs = qs.astype(float)
    for i, row in enumerate(qs):
        for j, (v, joint) in enumerate(zip(row, arm.joints)):
            if not np.isfinite(v):
                raise TuneError(f"{where}: row {i + 1}, q{j + 1} = {v:g} is not finite")
            if joint.limits and not joint.limits[0] <= v <= joint.limits[1]:
                raise TuneError(
                    f"{where}: row {i + 1}, q{j + 1} = {v:g} is outside its joint limits "
                    f"{joint.limits[0]:g}:{joint.limits[1]:g}"
                )
    return qs


def subset(qs: np.ndarray, n: int, seed: int) -> np.ndarray:
    """``n`` of the rows of ``qs`` (all if it has no more), chosen from stream (seed, 0), in order."""
    if n >= len(qs):
        return qs
    rows = np.random.default_rng([seed, 0]).choice(len(qs), n, replace=False)
    return qs[np.sort(rows)]


def configurations(n: int) -> str:
    """'1 configuration', 'n configurations': --samples 1 read '1 configurations' (pass 11)."""
    return f"{n} configuration{'' if n == 1 else 's'}"


def _where(arm: Arm, worst: dict) -> dict:
    return {
        "radius": worst["radius"],
        "q": [float(v) for v in worst["q"]],
        "q_deg": [float(np.rad2deg(v)) if j.revolute else float(v) for v, j in zip(worst["q"], arm.joints)],
        "selection": selection_label(arm, worst["selection"]),
        "k": worst["k"],
    }


def evidence_sample(arm: Arm, n: int, seed: int, box: dict | None = None, at=None) -> np.ndarray:
    """The evidence's fresh configurations: ``n`` from the seed's stream 1 (the search's is 0)."""
    return sample(arm, n, seed, 1, box, at)


def evidence_problem(problem: Problem, qs: np.ndarray) -> Problem:
    """The evidence's problem: ``problem`` on the configurations ``qs`` with the stiffness grid
    twice as fine (refined around the worst as the search's is)."""
    return Problem(**{**problem.__dict__, "qs": qs, "points_per_decade": 2 * problem.points_per_decade})


def run(
    problem: Problem,
    seed: int,
    workers: int = 1,
    show=None,
    evidence_factor: int = 10,
    box: dict | None = None,
    at=None,
    step: float | None = None,
    trajectory: tuple[str, np.ndarray] | None = None,
) -> dict:
    """Search on ``problem``'s sample, then the evidence: the tuned gains and the defaults on a
    fresh sample (stream 1 of the seed, ``evidence_factor`` x the configurations, the stiffness
    grid twice as fine); with a ``trajectory`` (its name, its configurations: --configurations,
    of which ``problem.qs`` is a subset), on every configuration of it instead. The verdict is
    "feasible" only where the worst radius is < 1 on both samples and the bandwidth (if asked)
    is reached on both, and a ``step`` (m, rad; --step) stays within the effort limits on both
    (:func:`step_limit`, :func:`step_use`)."""
    arm = problem.arm
    fixed, limit = None, None
    if step is not None:
        limit = step_limit(problem, step)
        problem = Problem(**{**problem.__dict__, "w_step": limit["w"]})
        if limit["w"] < W_MIN:  # nothing meets the step: the best radius at the lowest w searched
            fixed = {"log10 w": math.log10(W_MIN)}
    found = search(problem, seed, workers, show=show, fixed=fixed)
    tuned = gains_of(problem, found["x"])
    on_search = evaluate(problem, tuned)
    if trajectory is None:
        n_evidence = evidence_factor * len(problem.qs)
        evidence_qs = evidence_sample(arm, n_evidence, seed, box, at)
        searched = f"{configurations(len(problem.qs))} (seed {seed}, stream 0)"
        checked = f"A fresh sample: {n_evidence} configurations (stream [{seed}, 1])"
    else:
        name, evidence_qs = trajectory
        n_evidence = len(evidence_qs)
        part = (
            "all" if len(problem.qs) == n_evidence else f"a seeded subset (stream 0) of {len(problem.qs)} of"
        )
        searched = f"{part} the {n_evidence} configurations of {name}"
        checked = (
            f"Every configuration of {name}: {n_evidence}, {len(problem.qs)} of them in the search, so this "
            "is not an independent sample"
            + (
                ""
                if n_evidence >= evidence_factor * len(problem.qs)
                else f" (nor {evidence_factor}x the search's)"
            )
        )
    evidence = evidence_problem(problem, evidence_qs)
    started = time.perf_counter()
    on_evidence = evaluate(evidence, tuned, per_configuration=True)
    name, base = defaults(arm)
    on_defaults = evaluate(evidence, base, per_configuration=True)
    if show is not None:
        show("tune: evidence", 1.0, f"{n_evidence} configurations, {time.perf_counter() - started:.1f} s")
    bw_search, bw_evidence = bandwidth_of(problem, tuned), bandwidth_of(evidence, tuned)
    bw_defaults = bandwidth_of(evidence, base)
    reasons = []
    if on_search["radius"] >= 1:
        reasons.append(f"worst radius {on_search['radius']:.6f} >= 1 on the search sample")
    if on_evidence["radius"] >= 1:
        reasons.append(f"worst radius {on_evidence['radius']:.6f} >= 1 on the independent sample")
    if problem.bandwidth:
        for where, bw in (("search", bw_search), ("independent", bw_evidence)):
            if bw["hz"] < problem.bandwidth:
                reasons.append(
                    f"bandwidth {bw['hz']:.4g} Hz < {problem.bandwidth:g} Hz on the {where} sample"
                )
    steps = None
    if step is not None:
        steps = _step_summary(
            arm, limit, step, step_use(problem, tuned, step), step_use(evidence, tuned, step)
        )
        reasons += steps["reasons"]
    per_q = on_evidence.pop("per_configuration")
    per_q_defaults = on_defaults.pop("per_configuration")
    order = np.argsort(-per_q)[:5]
    # J's singular values where the tuned gains do worst: a worst case at a singularity (a
    # straight elbow within the limits) is what an infeasible result most often comes from,
    # and a --box clear of it the way out
    q = on_evidence["q"]  # None where every entry failed
    sigma = [math.nan] if q is None else np.linalg.svd(problem.lib.jacobian(q), compute_uv=False)
    result = {
        "arm": arm.name,
        "worst_jacobian_sigma": [float(sigma[-1]), float(sigma[0])],
        "arm_sha256": arm.sha256,
        "feasible": not reasons,
        "reasons": reasons,
        "formulation": problem.formulation,
        "rate": 1.0 / problem.period,
        "period": problem.period,
        "delay": problem.delay,
        "stiffness": list(problem.stiffness),
        "rotational_stiffness": list(problem.rotational),
        "selections": [selection_label(arm, S) for S in problem.selections],
        "bandwidth_required": problem.bandwidth,
        "q_ref": [float(v) for v in problem.q_ref],
        "joint_units": ["deg" if j.revolute else "m" for j in arm.joints],  # of the report's q
        "m_diag": [float(v) for v in problem.m_diag],
        "m_bar": mean_inertia(problem.m_diag),
        "m_effective": [float(v) for v in effective_inertia(problem.m_diag, found["x"][4])],
        "seed": seed,
        "parameters": dict(zip(names(problem), map(float, found["x"]))),
        "w": 10.0 ** found["x"][0],
        "zeta": float(found["x"][1]),
        "alpha": float(found["x"][4]),
        "gains": tuned.as_lists(),
        "search": {
            "configurations": len(problem.qs),
            "sample": searched,
            "stiffness_grid": [float(k) for k in problem.grid()],
            "refine": problem.refine,
            "de_generations": found["de_generations"],
            "de_objective": found["de_objective"],
            "objective": found["objective"],
            "evaluations": found["evaluations"],
            "seconds": found["seconds"],
            "worst": _where(arm, on_search),
            "bandwidth_hz": bw_search["hz"],
            "failed_entries": on_search["failed"],
        },
        "evidence": {
            "configurations": n_evidence,
            "sample": checked,
            "stream": [seed, 1] if trajectory is None else None,
            "stiffness_grid": [float(k) for k in evidence.grid()],
            "worst": _where(arm, on_evidence),
            "bandwidth_hz": bw_evidence["hz"],
            "failed_entries": on_evidence["failed"],
            "worst_configurations": [
                {"q": [float(v) for v in evidence.qs[i]], "radius": float(per_q[i])} for i in order
            ],
            "radius_quantiles": {str(p): float(np.quantile(per_q, p)) for p in (0.5, 0.9, 0.99, 1.0)},
        },
        "defaults": {
            "name": name,
            "gains": base.as_lists(),
            "worst": _where(arm, on_defaults),
            "bandwidth_hz": bw_defaults["hz"],
            "radius_quantiles": {
                str(p): float(np.quantile(per_q_defaults, p)) for p in (0.5, 0.9, 0.99, 1.0)
            },
        },
        "pareto": [
            {"w": float(r["w"]), "radius": r["radius"], "bandwidth_hz": r["bandwidth_hz"], "x": r["x"]}
            for r in found["pareto"]
        ],
        "knee": found["knee"],
        "step": steps,
        "configurations_file": None if trajectory is None else trajectory[0],
        "_per_configuration": (per_q, per_q_defaults),
    }
    if problem.force_filter:  # only then: without --force-filter every output is as before it
        result["force_filter"] = {"tau_f": tuned.tau_f, "bounds": list(tau_f_bounds(problem))}
    return result


STEP_ROUNDING = 1e-9  # relative: kp at w_step meets the limit up to a few roundings of w^2 m_i |theta|
STEP_BINDS = 1e-3  # the step's constraint binds where the tuned gains use > 1 - this of a limit


def _step_summary(arm: Arm, limit: dict, step: float, on_search: float, on_evidence: float) -> dict:
    """--step's part of the result: w's bound and where it is, the share of the effort limit the
    tuned gains use on each sample, whether the bound binds, and the reasons it is not met."""
    where = None
    if limit["q"] is not None:
        where = {
            "q": [float(v) for v in limit["q"]],
            "selection": selection_label(arm, limit["selection"]),
            "row": limit["row"],
            "joint": f"q{limit['joint'] + 1}",
            "why": limit["why"],
            "alpha": limit["alpha"],
        }
    reasons = []
    if limit["w"] < W_MIN:
        reasons.append(
            f"--step {step:g}: no w >= {W_MIN:g} rad/s meets it (w <= {limit['w']:.4g} rad/s: "
            f"{where['why']} on {where['joint']}, row {where['row']}, selection {where['selection']})"
        )
    else:
        for name, use in (("search", on_search), ("independent", on_evidence)):
            if use > 1 + STEP_ROUNDING:
                reasons.append(f"--step {step:g}: {use:.4g} x an effort limit on the {name} sample")
    return {
        "size": step,
        "w_max": None if math.isinf(limit["w"]) else limit["w"],  # None: no limited joint moves
        "where": where,
        "use_search": on_search,
        "use_independent": on_evidence,
        "binds": on_search > 1 - STEP_BINDS,
        "reasons": reasons,
    }


def _grid_words(grid: list, how: str) -> str:
    """The stiffness grid as the report says it: one stiffness (--stiffness K) is no grid, and is
    neither refined nor twice as fine ('1 points (twice as fine)', pass 10)."""
    if len(grid) == 1:
        return f"the one stiffness {grid[0]:g} N/m"
    return f"stiffness grid of {len(grid)} points, {grid[0]:g} to {grid[-1]:g} N/m, {how}"


def _fmt_q(q: list, units: list) -> str:
    """A configuration as the report gives it: each joint in its unit, deg or m ('deg/m' after
    the values read as a unit of its own, pass 11), rad converted, as --box and --at take it."""
    return ", ".join(f"{math.degrees(v):.2f} deg" if u == "deg" else f"{v:.4f} m" for v, u in zip(q, units))


def _fmt_where(w: dict, units: list) -> str:
    k = "free space" if not w["k"] else f"k = {w['k']:.4g} N/m"
    q = _fmt_q(w["q"], units)
    return f"{w['radius']:.6f} at q = ({q}), selection {w['selection']} (position:force), {k}"


def _filter_lines(s: dict) -> list[str]:
    """The report's line of the force filter: with --force-filter only."""
    if "force_filter" not in s:
        return []
    tau_f, (lo, hi) = s["force_filter"]["tau_f"], s["force_filter"]["bounds"]
    return [
        f"- force_filter (tau_f) = {tau_f:.6g} s = {tau_f / s['period']:.4g} T, the filter's pole "
        f"a = exp(-T / tau_f) = {math.exp(-s['period'] / tau_f):.6g} (--force-filter: searched in "
        f"[{lo:.4g}, {hi:.4g}] s)"
    ]


def _singular_lead(s: dict) -> str:
    """What an infeasible verdict adds when the independent sample's worst case is near a
    singularity of J (sigma_min < SINGULAR_RATIO sigma_max): the likely cause and the way out."""
    lo, hi = s["worst_jacobian_sigma"]
    if s["feasible"] or not lo < SINGULAR_RATIO * hi:  # nan (no worst case): no lead
        return ""
    return (
        f". The independent sample's worst case is near a singularity of J (smallest singular value "
        f"{lo:.3g}, largest {hi:.3g}), where the position map's gain grows without bound: a --box "
        "(or --configurations) that keeps clear of it may be feasible"
    )


def report(s: dict) -> str:
    """report.md: the verdict, the gains, where the worst case is, the evidence, the Pareto table."""
    g, srch, ev, d = s["gains"], s["search"], s["evidence"], s["defaults"]
    verdict = (
        "**feasible**: the tuned gains have radius < 1 on every sampled case"
        if s["feasible"]
        else "**infeasible**: no gains found meet the requirements (" + "; ".join(s["reasons"]) + "); "
        "the best found are below, and they are not a success"
    )
    verdict += _singular_lead(s)
    bw = f", bandwidth >= {s['bandwidth_required']:g} Hz" if s["bandwidth_required"] else ""
    lines = [
        f"# hybridgen tune {s['arm']}: {s['formulation']}, {s['rate']:g} Hz, delay {s['delay']}{bw}",
        "",
        verdict + ".",
        "",
        f"Selections (position:force): {'; '.join(s['selections'])}. {surface(s)}",
        "",
        "## Gains",
        "",
        f"w = {s['w']:.6g} rad/s, zeta = {s['zeta']:.6g}, alpha = {s['alpha']:.6g}; kp_i = w^2 m_i, "
        "kv_i = 2 zeta w m_i with m_i = M_ii^alpha mbar^(1 - alpha) "
        f"= {', '.join(f'{m:.6g}' for m in s['m_effective'])}: "
        f"M_ii = {', '.join(f'{m:.6g}' for m in s['m_diag'])} at the middle of the joint limits "
        f"q = ({_fmt_q(s['q_ref'], s['joint_units'])}), mbar = {s['m_bar']:.6g} their geometric "
        "mean (alpha = 1: gains proportional to M_ii, 0: the same on every joint).",
        "",
        f"- kp = {', '.join(f'{v:.6g}' for v in g['kp'])}",
        f"- kv = {', '.join(f'{v:.6g}' for v in g['kv'])}",
        f"- kf = {', '.join(f'{v:.6g}' for v in g['kf'])}",
        f"- force_damping (kd) = {', '.join(f'{v:.6g}' for v in g['kd'])}",
        *_filter_lines(s),
        "",
        "kf and force_damping are per task row, as the C controller takes them; the search has one "
        "value of each, written on every row.",
        "",
        "## Search",
        "",
        f"{srch['sample'][0].upper() + srch['sample'][1:]}, "
        f"{_grid_words(srch['stiffness_grid'], 'refined %d times around the worst' % srch['refine'])}; "
        f"differential evolution ({srch['de_generations']} generations, best {srch['de_objective']:.6f}) "
        f"and Nelder-Mead (and the trade-off's): {srch['evaluations']} candidate evaluations in "
        f"{srch['seconds']:.1f} s.",
        "",
        f"Worst radius on the search sample: {_fmt_where(srch['worst'], s['joint_units'])}.",
        f"Slowest position pole (free space): {srch['bandwidth_hz']:.4g} Hz.",
    ]
    if s["step"]:
        st = s["step"]
        w = st["where"] or {}
        lines += [
            "",
            f"Step (--step {st['size']:g} m or rad on one position row): the effort limits allow "
            + ("any w" if st["w_max"] is None else f"w <= {st['w_max']:.6g} rad/s")
            + f" ({w.get('why', 'no limited joint moves')}"
            + (
                f" on {w['joint']}, row {w['row']}, selection {w['selection']}, at alpha = {w['alpha']:g}"
                if w
                else ""
            )
            + f"); the tuned gains use {st['use_search']:.4g} of a limit on the search sample, "
            f"{st['use_independent']:.4g} on the evidence's: the constraint "
            + ("**binds**." if st["binds"] else "does not bind."),
        ]
    if s["pareto"]:
        lines += [
            "",
            "## Trade-off (no --bandwidth given)",
            "",
            "Best worst-case radius at fixed w (zeta, kf, kd, alpha"
            + (", tau_f" if "force_filter" in s else "")
            + " polished by Nelder-Mead from the "
            "optimum's):",
            "",
            "| w (rad/s) | alpha | slowest position pole (Hz) | worst radius | |",
            "|---|---|---|---|---|",
        ]
        for i, r in enumerate(s["pareto"]):
            mark = "knee (chosen)" if i == s["knee"] else ""
            lines.append(
                f"| {r['w']:.4g} | {r['x'][4]:.3g} | {r['bandwidth_hz']:.4g} | {r['radius']:.6f} | {mark} |"
            )
        lines += [
            "",
            "The knee is the largest w whose stability margin 1 - radius is at least half of the best "
            "margin in the table (if none is stable: the smallest radius); the gains above are the knee's.",
        ]
    lines += [
        "",
        "## Evidence (sampled, not a proof)",
        "",
        f"{ev['sample']}; {_grid_words(ev['stiffness_grid'], '(twice as fine) refined around the worst')}.",
        "",
        f"- tuned: worst {_fmt_where(ev['worst'], s['joint_units'])}",
        f"- search's worst was {srch['worst']['radius']:.6f}: the independent sample's is "
        f"{ev['worst']['radius'] - srch['worst']['radius']:+.3g} from it",
        f"- {d['name']}: worst {_fmt_where(d['worst'], s['joint_units'])}",
        f"- slowest position pole: tuned {ev['bandwidth_hz']:.4g} Hz, defaults {d['bandwidth_hz']:.4g} Hz",
        "",
        "| per-configuration worst radius | tuned | defaults |",
        "|---|---|---|",
    ]
    for p in ev["radius_quantiles"]:
        lines.append(f"| quantile {p} | {ev['radius_quantiles'][p]:.6f} | {d['radius_quantiles'][p]:.6f} |")
    # in the worst lines' units (tune.json has them in rad)
    lines += ["", "The tuned gains' five worst configurations of the independent sample:", ""]
    for c in ev["worst_configurations"]:
        lines.append(f"- q = ({_fmt_q(c['q'], s['joint_units'])}): {c['radius']:.6f}")
    lines += [
        "",
        "This is sampled evidence: the loop was evaluated at these configurations, selections and "
        "stiffnesses only; between them nothing is proven (`hybridgen certify` proves over boxes).",
        "",
    ]
    return "\n".join(lines)


def figure(s: dict, path) -> None:
    """The distribution of the per-configuration worst radius on the independent sample, as the
    rate ln(radius) / T (1/s; < 0 stable), tuned and defaults in their own panels (their ranges
    differ by orders of magnitude); failed entries are left out. The count axis is logarithmic and
    the unstable configurations are red, so one of them beside hundreds of stable ones shows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    names = ("tuned", s["defaults"]["name"].split(" (")[0])
    # stable blue in both panels, as in stability.png, where orange means "violates eq. 13"
    for ax, values, name in zip(axes, s["_per_configuration"], names):
        values = values[values < BAD]
        rate = np.log(values) / s["period"]
        unstable = rate >= 0.0
        bins = np.histogram_bin_edges(rate, bins=50)
        ax.hist(rate[~unstable], bins=bins, color="tab:blue", log=True, label="stable")
        if unstable.any():
            ax.hist(rate[unstable], bins=bins, color="tab:red", log=True, label="unstable")
        ax.axvline(0.0, color="k", lw=1, ls="--", label="stability boundary (radius 1)")
        ax.set_title(
            f"{name}: worst {values.max():.6f}, {int(unstable.sum())} of {len(rate)} unstable", fontsize=9
        )
        ax.set_xlabel("ln(worst radius) / T (1/s), per configuration")
        ax.set_ylabel("configurations (log scale)")
        ax.set_ylim(bottom=0.7)  # a bar of one shows, and no tick below one configuration (0.1, 0.01)
        ax.yaxis.set_minor_locator(matplotlib.ticker.NullLocator())  # nor minor ticks at 0.8, 0.9
        ax.legend(fontsize=7)
    fig.suptitle(
        f"{s['arm']}: {s['evidence']['configurations']} configurations of the independent sample, "
        f"worst over selections and stiffness",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def gains_yaml(s: dict) -> str:
    import yaml

    g = s["gains"]
    data = {
        "arm": s["arm"],
        "arm_sha256": s["arm_sha256"],  # of the arm file: --gains refuses a file of another arm
        "status": "feasible" if s["feasible"] else "infeasible",
        "kp": g["kp"],
        "kv": g["kv"],
        "kf": g["kf"],
        "force_damping": g["kd"],
        **({"force_filter": s["force_filter"]["tau_f"]} if "force_filter" in s else {}),
        "parameters": {"w": s["w"], "zeta": s["zeta"], "alpha": s["alpha"], "m_bar": s["m_bar"]},
        "settings": {
            "rate": s["rate"],
            "period": s["period"],
            "delay": s["delay"],
            "formulation": s["formulation"],
            "stiffness": s["stiffness"],
            "rotational_stiffness": s["rotational_stiffness"],
            "selections": s["selections"],
            "bandwidth": s["bandwidth_required"],
            "step": None if not s["step"] else s["step"]["size"],
            "configurations": s["configurations_file"],
        },
        "worst_radius": {
            "search": s["search"]["worst"]["radius"],
            "independent": s["evidence"]["worst"]["radius"],
        },
    }
    head = (
        f"# Gains of {s['arm']} by hybridgen tune (hybridgen docs tune); see report.md for the evidence.\n"
        "# kf, force_damping: per task row; the search has one value of each, written on every row.\n"
        + (
            "# force_filter: the force filter's time constant tau_f (s), --force-filter's.\n"
            if "force_filter" in s
            else ""
        )
    )
    return head + yaml.safe_dump(data, sort_keys=False, default_flow_style=None)


def surface(s: dict) -> str:
    """The report's line on the surface: the rotational interval only where a selection has a
    rotational force row (the Panda's table, x,y,rx,ry,rz:z, has none: its report gave one)."""
    k, kr = s["stiffness"], s["rotational_stiffness"]
    text = f"Surface: free space and k in [{k[0]:g}, {k[1]:g}] N/m along the"
    force_rows = {row for label in s["selections"] for row in label.split(":")[1].split(",")}
    if any(row.startswith("r") for row in force_rows):
        return f"{text} translational force rows, [{kr[0]:g}, {kr[1]:g}] N m/rad along the rotational ones."
    return f"{text} force rows."


def gains_header(s: dict) -> str:
    """gains.h: the gains as constant arrays for a firmware loop (plain C99)."""
    name, g = s["arm"], s["gains"]
    macro = name.upper()

    def array(what, values, unit):
        body = ", ".join(f"{v:.17g}" for v in values)
        return f"static const double {name}_tuned_{what}[{len(values)}] = {{{body}}}; /* {unit} */"

    status = "feasible" if s["feasible"] else "INFEASIBLE: " + "; ".join(s["reasons"])
    return "\n".join(
        [
            f"/* {name}: gains tuned by hybridgen tune (hybridgen docs tune). */",
            "/* Generated file, do not edit: regenerate the folder with",
            f"     {s['command']} --out <this folder> */",
            f"/* {s['formulation']}, {s['rate']:g} Hz, delay {s['delay']}, stiffness "
            f"{s['stiffness'][0]:g}..{s['stiffness'][1]:g} N/m; {status}. */",
            f"/* kp_i = w^2 m_i, kv_i = 2 zeta w m_i, m_i = M_ii^alpha mbar^(1 - alpha): w = {s['w']:.17g} "
            f"rad/s, zeta = {s['zeta']:.17g}, alpha = {s['alpha']:.17g}, mbar = {s['m_bar']:.17g}. */",
            f"#ifndef {macro}_TUNED_GAINS_H",
            f"#define {macro}_TUNED_GAINS_H",
            "",
            f"#define {macro}_TUNED_PERIOD {s['period']:.17g} /* s */",
            f"#define {macro}_TUNED_DELAY {s['delay']} /* periods */",
            f"#define {macro}_TUNED_FEASIBLE {1 if s['feasible'] else 0}",
            f"#define {macro}_TUNED_FORMULATION {macro}_{s['formulation'].upper()} /* the library's */",
            f'#define {macro}_TUNED_SELECTIONS "{";".join(s["selections"])}" /* position:force task rows, '
            "as --selection takes them */",
            array("kp", g["kp"], "N m/rad or N/m, per joint"),
            array("kv", g["kv"], "N m s/rad or N s/m, per joint"),
            array("kf", g["kf"], "dimensionless, per task row"),
            array("kd", g["kd"], "force-direction damping, N s/m or N m s/rad, per task row"),
            *(
                [f"#define {macro}_TUNED_TAU_F {s['force_filter']['tau_f']:.17g} /* s, force filter */"]
                if "force_filter" in s
                else []
            ),
            "",
            "/* Prefix-free names, as hybridgen_arm.h gives the library's, for a loop written once for",
            "   any arm (examples/control_loop); the formulation's needs the arm's header. */",
            *(
                f"#define HG_TUNED_{what} {macro}_TUNED_{what}"
                for what in ("PERIOD", "DELAY", "FEASIBLE", "FORMULATION", "SELECTIONS")
                + (("TAU_F",) if "force_filter" in s else ())
            ),
            *(f"#define HG_TUNED_{what.upper()} {name}_tuned_{what}" for what in ("kp", "kv", "kf", "kd")),
            "",
            f"#endif /* {macro}_TUNED_GAINS_H */",
            "",
        ]
    )
