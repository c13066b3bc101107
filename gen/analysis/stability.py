"""`hybridgen stability`: how often each formulation is locally unstable, or violates eq. 13,
over an arm's joint space, for a set of selection matrices.

A run draws N samples of (configuration, selection matrix): the N samples are split evenly
over the selection matrices, and every selection matrix is evaluated on the same
ceil(N / number of selections) configurations, so that the selections are compared on
common samples. Configurations are uniform within the joint limits (unlimited revolute
joints in [-pi, pi], prismatic in [-0.5, 0.5] m). The verdicts come from the generated C library's
batch entry points (one ctypes call per chunk; ctypes releases the GIL, so chunks run on
every core): a configuration is locally unstable when ``margin`` > 0, and violates eq. 13
when lo < -tol or hi > 1 + tol, tol = CONDITION_TOL plus the rounding of the map the library
computes there (:func:`eq13_violated`).

A :class:`Loop` changes the loop whose poles give the first verdict (eq. 13 stays as it is: it
is kinematic): with a rate, the loop sampled at that rate with a delay of 0 or 1 period
(``poles_sampled``: unstable unless radius < 1); with a contact, the loop against a spring
Ke = k n n^T on the translational task rows (``poles_contact``, or ``poles_sampled`` with a rate),
kf = 0 and f_des = 0. A selection whose position rows include the normal (S n != 0) has no
equilibrium against the spring and is skipped.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..arm.armfile import Arm
from ..base.progress import bar as progress_bar
from ..evidence.verify import sample_q
from ..kit import contract
from ..library.loader import HybridgenError, Library

FORMULATIONS = contract.LABELS
KP, KV = 400.0, 40.0  # the sweep's default gains, the same on every joint (N m/rad, N m s/rad)
CHUNK = 5000


def diagonal_selections(arm: Arm) -> list[np.ndarray]:
    """Every 0/1 diagonal of the task rows but the zero matrix (which controls no position)."""
    return [np.diag(bits).astype(float) for bits in itertools.product((1, 0), repeat=arm.nt) if any(bits)]


def label(arm: Arm, S: np.ndarray) -> str:
    """The position-controlled rows of a diagonal S, e.g. 'x y rz'."""
    return " ".join(row for row, s in zip(arm.task, np.diag(S)) if s) or "none"


class LoopError(ValueError):
    """A --rate/--delay/--contact value that does not describe a loop of this arm."""


@dataclass(frozen=True)
class Loop:
    """The loop the verdicts are about: continuous (rate None) or sampled at ``rate`` Hz with
    ``delay`` periods of computation delay; free (normal None) or against a spring of
    ``stiffness`` N/m along the world unit vector ``normal``."""

    rate: float | None = None
    delay: int = 0
    normal: tuple[float, float, float] | None = None
    stiffness: float = 0.0

    def describe(self) -> str:
        when = (
            "continuous time (unstable: margin > 0)"
            if self.rate is None
            else f"sampled at {self.rate:g} Hz, delay {self.delay} (unstable: radius >= 1)"
        )
        if self.normal is None:
            return when + ", free space"
        n = ", ".join(f"{v:g}" for v in self.normal)
        return when + f", against k = {self.stiffness:g} N/m along n = ({n}), kf = 0, f_des = 0"


UNIT_TOL = 1e-3  # |n| = 1 within this (a normal typed with 3-4 digits), then normalized


def parse_contact(text: str) -> tuple[tuple[float, float, float], float]:
    """``"NX,NY,NZ,K"``: a unit normal in world x, y, z and a stiffness K > 0 (N/m)."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 4 or not all(np.isfinite(values)):
        raise LoopError(
            f"expected NX,NY,NZ,K (a unit normal in world x, y, z and a stiffness in N/m), got {text!r}"
        )
    n, k = np.array(values[:3]), values[3]
    if abs(np.linalg.norm(n) - 1.0) > UNIT_TOL:
        raise LoopError(
            f"the normal ({text.rsplit(',', 1)[0]}) must be a unit vector (|n| = {np.linalg.norm(n):.6g})"
        )
    if not k > 0:
        raise LoopError(f"the stiffness must be > 0 N/m, got {values[3]:g}")
    n = n / np.linalg.norm(n)
    return (float(n[0]), float(n[1]), float(n[2])), float(k)


def contact_stiffness(arm: Arm, loop: Loop) -> np.ndarray | None:
    """Ke = k n n^T on the task rows x, y, z that the task has (NT x NT), None without a contact.
    A normal with a component along an axis the task has no row for cannot be modelled."""
    if loop.normal is None:
        return None
    n = np.zeros(arm.nt)
    for axis, value in zip("xyz", loop.normal):
        if axis in arm.task:
            n[arm.task.index(axis)] = value
        elif abs(value) > UNIT_TOL:
            raise LoopError(
                f"the normal has a {axis} component ({value:g}) but {arm.name}'s task has no {axis} row "
                f"(task: {', '.join(arm.task)})"
            )
    return loop.stiffness * np.outer(n, n)


def has_equilibrium(S: np.ndarray, Ke: np.ndarray | None) -> bool:
    """False when S's position rows include the normal (S Ke != 0): the spring's force along the
    normal would be a position error the controller fights, so no equilibrium."""
    return Ke is None or not np.any(np.abs(S @ Ke) > 1e-12 * np.max(np.abs(Ke)))


def check_loop(arm: Arm, loop: Loop) -> tuple:
    """(Ke, the selections evaluated, the labels of those skipped), or :class:`LoopError`."""
    if loop.rate is None and loop.delay:
        raise LoopError("--delay needs --rate (a delay is in periods of the sampled loop)")
    Ke = contact_stiffness(arm, loop)
    every = diagonal_selections(arm)
    selections = [S for S in every if has_equilibrium(S, Ke)]
    if not selections:
        raise LoopError(
            "every selection matrix position-controls the normal: none has an equilibrium against it"
        )
    return Ke, selections, [label(arm, S) for S in every if not has_equilibrium(S, Ke)]


@dataclass
class Verdicts:
    unstable: np.ndarray  # bool per configuration
    violates: np.ndarray
    failed: np.ndarray  # a C status other than OK (e.g. ORIGINAL at a singular J)


def unstable(lib: Library, qs: np.ndarray, S, kp, kv, formulation: str, loop: Loop, Ke) -> tuple:
    """(unstable, status) per configuration for the loop ``loop``."""
    nt = S.shape[0]
    if loop.rate is not None:
        spring = np.zeros((nt, nt)) if Ke is None else Ke
        out = lib.poles_sampled_batch(
            qs, S, kp, kv, np.zeros(nt), spring, formulation, 1.0 / loop.rate, loop.delay
        )
        return ~(out[4] < 1.0), out[5]
    if Ke is None:
        _, _, _, margin, status = lib.poles_batch(qs, S, kp, kv, formulation)
        return margin > 0, status
    margin, status = np.zeros(len(qs)), np.zeros(len(qs), dtype=np.intc)
    for j, q in enumerate(qs):  # no batch form: one call per configuration
        try:
            margin[j] = lib.poles_contact(q, S, kp, kv, np.zeros(nt), Ke, formulation)[3]
        except HybridgenError as exc:
            status[j] = exc.code
    return margin > 0, status


# The map T the library computes has eigenvalue errors of about eps cond(A), A the matrix it
# inverts: the rows of J that S selects (MIN_NORM, DAMPED) or J (ORIGINAL). Measured up to
# 0.5 eps cond(A) (the 2R with S = I near theta2 = 0, a finger URDF near its singular
# configurations, cond up to 5e9), where MIN_NORM's exact eigenvalues are 0 and 1: with
# CONDITION_TOL alone (1e-9) every configuration with cond above ~1e7 read as a violation.
ROUNDING = 10.0  # the allowance: ROUNDING NQ eps cond(A), 20 NQ times the worst measured


def conditioning(lib: Library, q, S, formulation: str) -> float:
    """cond(A) at q (see ROUNDING): A = the rows of J in S's range (the eigenvectors of S with
    eigenvalue 1: S's rows for a 0/1 diagonal), or J for ORIGINAL; inf where A is singular."""
    J = lib.jacobian(q)
    if formulation != "original":
        w, v = np.linalg.eigh(0.5 * (S + S.T))
        J = v[:, w > 0.5].T @ J
    s = np.linalg.svd(J, compute_uv=False)
    return float(s[0] / s[-1]) if s.size and s[-1] > 0 else math.inf


def eq13_violated(lib: Library, qs: np.ndarray, S, formulation: str, lo, hi) -> np.ndarray:
    """Per configuration, eq. 13 violated: lo < -tol or hi > 1 + tol, tol = CONDITION_TOL +
    ROUNDING NQ eps cond(A) (cond only where CONDITION_TOL alone would say violated)."""
    numerics = lib.manifest["numerics"]
    excess = np.maximum(-np.asarray(lo), np.asarray(hi) - 1.0)
    out = excess > numerics["condition_tol"]
    for i in np.nonzero(out)[0]:
        rounding = ROUNDING * lib.nq * numerics["eps"] * conditioning(lib, qs[i], S, formulation)
        out[i] = excess[i] > numerics["condition_tol"] + rounding
    return out


class Stopped(Exception):
    """The sweep was stopped (Ctrl-C) before this pair's configurations were all evaluated."""


def evaluate(
    lib: Library,
    qs: np.ndarray,
    S,
    kp,
    kv,
    formulation: str,
    loop: Loop = Loop(),
    Ke=None,
    stop: threading.Event | None = None,
) -> Verdicts:
    """The verdicts of one (S, formulation) pair, a chunk per batch call; ``stop`` set ends it
    between two chunks (raising :class:`Stopped`)."""
    parts = []
    for i in range(0, len(qs), CHUNK):
        if stop is not None and stop.is_set():
            raise Stopped
        chunk = qs[i : i + CHUNK]
        bad, status = unstable(lib, chunk, S, kp, kv, formulation, loop, Ke)
        lo, hi, status2 = lib.sufficient_condition_batch(chunk, S, formulation)
        failed = (status != 0) | (status2 != 0)
        parts.append((bad & ~failed, eq13_violated(lib, chunk, S, formulation, lo, hi) & ~failed, failed))
    return Verdicts(*(np.concatenate([p[k] for p in parts]) for k in range(3)))


def too_fast_joints(arm: Arm, lib: Library, kv, loop: Loop, n: int = 64) -> list[str]:
    """Joints whose velocity gain a loop at ``loop.rate`` cannot carry on the joint's own
    inertia: a = kv_i T / M_ii over n sampled configurations (seed 0) reaches the bound of a
    sampled damper on a lone mass, v_(k+1) = (1 - a) v_k (delay 0: stable iff a < 2) or
    v_(k+1) = v_k - a v_(k-1) (delay 1: iff a < 1). A hint about the gains, not a verdict: the
    arm's coupling moves the true limit."""
    if loop.rate is None:
        return []
    qs = sample_q(arm, np.random.default_rng(0), n)
    lightest = np.min([np.diag(lib.inertia(q)) for q in qs], axis=0)
    a = np.asarray(kv, float) / loop.rate / lightest
    bound = 2.0 if loop.delay == 0 else 1.0
    return [f"q[{i}]: kv T / M_ii up to {a[i]:.3g} (>= {bound:g})" for i in np.nonzero(a >= bound)[0]]


def run(
    arm: Arm,
    lib: Library,
    samples: int,
    kp,
    kv,
    seed: int = 0,
    workers: int | None = None,
    progress=sys.stderr,
    loop: Loop = Loop(),
) -> dict:
    Ke, selections, skipped = check_loop(arm, loop)
    per_selection = -(-samples // len(selections))
    qs = sample_q(arm, np.random.default_rng(seed), per_selection)
    tasks = [(label(arm, S), S, formulation) for S in selections for formulation in FORMULATIONS]
    verdicts, start = {}, time.perf_counter()
    show = progress_bar(progress) if progress is not None else None
    # ctypes releases the GIL during each call, so the tasks run on every core. On Ctrl-C the
    # pool's exit still waits for the running tasks: stop ends them within a chunk, not a pair
    # (a pair of 400000 configurations took a minute, and so did Ctrl-C).
    stop = threading.Event()
    with ThreadPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool:
        try:
            futures = {
                pool.submit(evaluate, lib, qs, S, kp, kv, formulation, loop, Ke, stop): (name, formulation)
                for name, S, formulation in tasks
            }
            for done, future in enumerate(as_completed(futures), 1):
                verdicts[futures[future]] = future.result()
                if show is not None:
                    detail = (
                        f"{done}/{len(tasks)} (S, formulation) pairs x {per_selection} configurations, "
                        f"{time.perf_counter() - start:.1f} s"
                    )
                    show("stability sweep", done / len(tasks), detail)
        except BaseException:  # Ctrl-C: drop the queued tasks and stop the running ones
            stop.set()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    rows = []
    for name in dict.fromkeys(name for name, _, _ in tasks):
        row = {"selection": name}
        for formulation in FORMULATIONS:
            v = verdicts[(name, formulation)]
            row.update(
                {
                    f"{formulation}_unstable": float(v.unstable.mean()),
                    f"{formulation}_violates": float(v.violates.mean()),
                    f"{formulation}_failed": float(v.failed.mean()),
                }
            )
        rows.append(row)
    return {
        "arm": arm.name,
        "samples": samples,
        "evaluated": per_selection * len(selections),
        "configurations_per_selection": per_selection,
        "seed": seed,
        "kp": [float(v) for v in kp],
        "kv": [float(v) for v in kv],
        "seconds": time.perf_counter() - start,
        "loop": loop.describe(),
        "skipped": skipped,
        "rows": rows,
        "qs": qs,
        "verdicts": verdicts,
    }


def heading(arm: Arm, result: dict) -> str:
    """The report's first line: what was evaluated, and why it differs from the request."""
    n, per = len(result["rows"]), result["configurations_per_selection"]
    counted = f"{result['evaluated']} samples ({n} selection matrices x {per} configurations)"
    if result["evaluated"] != result["samples"]:
        counted += (
            f"; {result['samples']} requested, rounded up so that every selection matrix is "
            "evaluated on the same configurations"
        )
    # 6 significant digits, as tune's report gives them: a tuned gain's 17 (stability.json has them
    # exact) made the title hundreds of characters long
    kp, kv = (", ".join(f"{v:.6g}" for v in result[k]) for k in ("kp", "kv"))
    line = f"# Stability of {arm.name}: {counted}, kp = [{kp}], kv = [{kv}]"
    line += (
        f"\n\nLoop: {result.get('loop', Loop().describe())}; eq. 13 is kinematic, the same for every loop."
    )
    if result.get("skipped"):
        line += (
            f"\n\nnote: skipped the selections {', '.join(result['skipped'])}: their position rows include "
            "the normal, so they have no equilibrium against it"
        )
    return line


def table(result: dict) -> str:
    head = (
        "| position-controlled rows | original: unstable | original: violates eq. 13 | "
        "min-norm: unstable | min-norm: violates eq. 13 | damped: unstable | damped: violates eq. 13 | "
        "failed (original / min-norm / damped) |"
    )
    lines = [head, "|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(
            f"| {r['selection']} | {r['original_unstable']:.2%} | {r['original_violates']:.2%} | "
            f"{r['min_norm_unstable']:.2%} | {r['min_norm_violates']:.2%} | "
            f"{r['damped_unstable']:.2%} | {r['damped_violates']:.2%} | "
            f"{r['original_failed']:.2%} / {r['min_norm_failed']:.2%} / {r['damped_failed']:.2%} |"
        )
    return "\n".join(lines)


MAX_COLUMNS = 6  # panels per row, so that the picture stays a size viewers open (<= 1920 px wide)
KEY_HEIGHT = 0.3  # inches under the panels for the key: one line of 8 pt text and markers
# characters of an axis label's line: at 10 pt, 28 fit along a 3.2 x 3.1 in panel's axes (a
# URDF's joint names run to 30 and more: 'q[1] finger_upper_to_middle_joint (deg)' ran into the
# next panel and past the picture's edge on one line)
LABEL_CHARS = 28


def joint_pairs(nq: int) -> list[tuple[int, int]]:
    """Joint pairs that show every joint once: (q[0], q[1]), (q[2], q[3]), ...; an odd last joint is
    paired with the one before it."""
    if nq == 1:
        return [(0, 0)]
    pairs = [(i, i + 1) for i in range(0, nq - 1, 2)]
    if nq % 2:
        pairs.append((nq - 2, nq - 1))
    return pairs


def axis_label(arm: Arm, j: int) -> str:
    """Joint j's axis, as the header indexes it (q[0] first) with the name the arm gives it (a
    URDF's joint name) and its unit: "q[0] panda_joint1 (deg)", "q[2] (m)"."""
    name = arm.joint_names[j]
    named = f" {name}" if name != f"q{j + 1}" else ""  # q<j+1>: the arm gave no name
    return f"q[{j}]{named} ({'deg' if arm.joints[j].revolute else 'm'})"


def wrapped(label: str, width: int = LABEL_CHARS) -> str:
    """``label`` on lines of at most ``width`` characters, broken after a space or an underscore
    (a joint name's own word breaks); a piece longer than ``width`` keeps a line of its own."""
    lines, line = [], ""
    for piece in re.split(r"(?<=[ _])", label):
        if line and len(line) + len(piece.rstrip()) > width:
            lines.append(line.rstrip())
            line = ""
        line += piece
    return "\n".join([*lines, line])


def _worst(verdicts: list[Verdicts]) -> Verdicts:
    """Per configuration, the verdict of the worst selection matrix."""
    return Verdicts(
        *(np.any([getattr(v, f) for v in verdicts], axis=0) for f in Verdicts.__dataclass_fields__)
    )


def figure(arm: Arm, result: dict, path: Path) -> Path:
    """Joint-space map of the verdicts. A 2-joint arm with at most MAX_COLUMNS selection matrices
    gets one panel per (formulation, S) over (q[0], q[1]); otherwise each formulation gets one row
    of joint pairs that together show every joint, a configuration marked by its worst verdict over
    the selection matrices: a projection, the other joints anywhere in their range, which the figure's
    title says. Axes span the samples; revolute joints in degrees, prismatic in metres, each named
    by its index in the header's q and its name (axis_label), on lines that fit the panel (wrapped)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["selection"] for r in result["rows"]]
    qs = result["qs"]
    if arm.nq == 2 and len(names) <= MAX_COLUMNS:
        panels = [
            (formulation, f"S: {name}", (0, 1), result["verdicts"][(name, formulation)])
            for formulation in FORMULATIONS
            for name in names
        ]
        columns = len(names)
    else:
        panels = []
        for formulation in FORMULATIONS:
            worst = _worst([result["verdicts"][(name, formulation)] for name in names])
            panels += [(formulation, f"worst of {len(names)} S", pair, worst) for pair in joint_pairs(arm.nq)]
        columns = min(len(joint_pairs(arm.nq)), MAX_COLUMNS)
    rows = -(-len(panels) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 3.1 * rows), squeeze=False)
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)

    def axis(j):
        return (np.rad2deg(qs[:, j]) if arm.joints[j].revolute else qs[:, j]), wrapped(axis_label(arm, j))

    for ax, (formulation, title, (i, j), v) in zip(axes.flat, panels):
        (x, xlabel), (y, ylabel) = axis(i), axis(j)
        ok = ~(v.unstable | v.violates | v.failed)
        for mask, color, text in (
            (ok, "tab:blue", "stable, eq. 13 holds"),
            (v.violates & ~v.unstable, "tab:orange", "violates eq. 13"),
            (v.unstable, "tab:red", "unstable"),
            (v.failed, "k", "singular"),
        ):
            ax.plot(
                x[mask],
                y[mask],
                ".",
                ms=1.5 if len(x) > 2000 else 4,  # few samples: dots one can see
                color=color,
                alpha=0.5 if color == "tab:blue" else 1,
                label=text,
            )
        # the samples' span (not the joint limits: +-10 rad URDF placeholders gave +-573 deg),
        # padded by 4 % so that the extreme samples are drawn whole, not cut by the frame;
        # one configuration: matplotlib's own limits around it
        if np.ptp(x) > 0:
            ax.set_xlim(x.min() - 0.04 * np.ptp(x), x.max() + 0.04 * np.ptp(x))
        if np.ptp(y) > 0:
            ax.set_ylim(y.min() - 0.04 * np.ptp(y), y.max() + 0.04 * np.ptp(y))
        ax.set_title(f"{formulation}, {title}", fontsize=9)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
    # the key below the panels, in a strip of its own: inside a panel it hid the samples there
    handles, labels = axes[0, 0].get_legend_handles_labels()
    key = fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    for handle in key.legend_handles:  # one size whatever the panels' dots (1.5 or 4 pt)
        handle.set_markersize(14)
    if arm.nq > 2:  # each panel shows two joints of configurations that differ in all of them
        fig.suptitle(
            f"{arm.name}: {len(qs)} sampled configurations of {arm.nq} joints,\n"
            "projected onto joint pairs (the other joints anywhere in their range)",
            fontsize=10,
        )
    else:  # the arm's name still heads the picture (pass 16: a 2-joint leg's had none)
        fig.suptitle(f"{arm.name}: {len(qs)} sampled configurations of {arm.nq} joint(s)", fontsize=10)
    fig.tight_layout(rect=(0, KEY_HEIGHT / fig.get_figheight(), 1, 1))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


class GainError(ValueError):
    """A --kp/--kv value that is not 1 or NQ positive numbers, or a --gains file that does not fit."""


def gains(text: str, nq: int) -> np.ndarray:
    """``"400"`` or ``"400,300,..."`` (NQ values) -> NQ finite gains > 0."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) == 1:
        values *= nq
    if len(values) != nq or not all(v > 0 and np.isfinite(v) for v in values):
        raise GainError(f"expected 1 or {nq} finite gains > 0, got {text!r}")
    return np.array(values)
