"""Reproduce Section 6 of Fisher & Mujtaba (1991) from the generated C library of the
paper's two-link arm (``generated/an_hollerbach_2r``): Figures 3-5, the theta2 at which the
original formulation's poles cross into the right half plane, and a time-domain check.

Every number comes from the C library through ctypes; numpy only sweeps, brackets,
integrates and plots.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..kit import contract
from ..library.loader import HybridgenError, Library

# Section 6 (An & Hollerbach 1987, Case 2): the bundled arm of that name.
ARM = "an_hollerbach_2r"
SELECTION = np.diag([0.0, 1.0])
KP, KV = np.array([2500.0, 400.0]), np.array([300.0, 30.0])
THETA1 = 0.0
EQUILIBRIUM = np.deg2rad([0.0, 60.0])
PERTURBATION = 2e-3  # rad, added to both joints
DURATION, STEP = 3.0, 5e-4  # s; RK4, |lambda| dt < 0.05 for every pole of the sweep
FORMULATIONS = contract.LABELS


def sweep_angles(step_deg: float = 0.25) -> np.ndarray:
    """theta2 in [-180, 180] deg, the singular points 0 and +-180 deg removed (as in the paper)."""
    angles = np.arange(-180.0, 180.0 + step_deg / 2, step_deg)
    return np.deg2rad(angles[np.abs(np.remainder(angles, 180.0)) > 1e-9])


def configurations(theta2: np.ndarray) -> np.ndarray:
    return np.column_stack([np.full_like(theta2, THETA1), theta2])


def inner_products(lib: Library, theta2: np.ndarray, theta_e: np.ndarray, formulation: str) -> np.ndarray:
    """Figure 3: theta_e^T theta_es, theta_es the joint error of the Cartesian error J theta_e."""
    out = []
    for q in configurations(theta2):
        xe = lib.jacobian(q) @ theta_e
        out.append(theta_e @ lib.joint_error(q, SELECTION, xe, formulation))
    return np.array(out)


def poles(lib: Library, theta2: np.ndarray, formulation: str):
    re, im, n_structural, margin, status = lib.poles_batch(
        configurations(theta2), SELECTION, KP, KV, formulation
    )
    if np.any(status != 0):
        bad = np.rad2deg(theta2[status != 0])
        raise HybridgenError(
            "poles_batch", int(status[status != 0][0]), "sweep", f"failed at theta2 = {bad} deg"
        )
    return re, im, n_structural, margin


def margin(lib: Library, theta2: float, formulation: str) -> float:
    return lib.poles(np.array([THETA1, theta2]), SELECTION, KP, KV, formulation)[3]


def crossings(lib: Library, theta2: np.ndarray, margins: np.ndarray, formulation: str) -> list[float]:
    """theta2 (rad) where margin changes sign, each bracketed then bisected to 1e-12 rad."""
    found = []
    for i in np.nonzero(np.sign(margins[:-1]) != np.sign(margins[1:]))[0]:
        a, b = theta2[i], theta2[i + 1]
        if abs(b - a) > 1e-2:  # across a removed singular point, not a crossing
            continue
        fa = margin(lib, a, formulation)
        while b - a > 1e-12:
            mid = 0.5 * (a + b)
            fm = margin(lib, mid, formulation)
            if np.sign(fm) == np.sign(fa):
                a, fa = mid, fm
            else:
                b = mid
        found.append(0.5 * (a + b))
    return found


@dataclass
class Response:
    """A simulated closed-loop trajectory; ``stopped`` names the C error if it ended early."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    stopped: str = ""
    y_error: np.ndarray = field(default_factory=lambda: np.zeros(0))


def simulate(lib: Library, formulation: str) -> Response:
    """The nonlinear closed loop: forward dynamics driven by hybrid_step, f = f_des = 0, kf = 0,
    target fk(EQUILIBRIUM), from EQUILIBRIUM + PERTURBATION on both joints, RK4."""
    target, zeros = lib.fk(EQUILIBRIUM), np.zeros(2)

    def rate(x):
        q, qd = x[:2], x[2:]
        tau = lib.hybrid_step(q, qd, target, SELECTION, zeros, zeros, KP, KV, zeros, formulation)
        return np.concatenate([qd, lib.forward_dynamics(q, qd, tau)])

    x, states, stopped = np.concatenate([EQUILIBRIUM + PERTURBATION, zeros]), [], ""
    states.append(x)
    for _ in range(int(round(DURATION / STEP))):
        try:
            k1 = rate(x)
            k2 = rate(x + STEP / 2 * k1)
            k3 = rate(x + STEP / 2 * k2)
            k4 = rate(x + STEP * k3)
        except HybridgenError as exc:  # e.g. ORIGINAL reaching a singular J
            stopped = str(exc)
            break
        x = x + STEP / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        states.append(x)
    states = np.array(states)
    y = np.array([lib.fk(q)[1, 3] - target[1, 3] for q in states[:, :2]])
    return Response(STEP * np.arange(len(states)), states[:, :2], states[:, 2:], stopped, y)


def damped_active(lib: Library, theta2: np.ndarray) -> int:
    """How many angles of the sweep have the selected row's singular value (its norm, one row)
    below the damping threshold, where DAMPED differs from MIN_NORM."""
    threshold = lib.manifest["damping"]["threshold"]
    rows = [np.linalg.norm(SELECTION @ lib.jacobian(q)) for q in configurations(theta2)]
    return int(np.sum(np.array(rows) < threshold))


def modal_growth_rate(lib: Library, response: Response, formulation: str, window: float = 0.02) -> float:
    """Rate (1/s) at which the trajectory's coordinate along the most unstable mode of the
    linearization (``closed_loop``) grows over the first ``window`` seconds (the linear
    regime). The joint error itself also carries the structural drift and the stable
    modes, so its norm is not a clean measure of the pole."""
    A = lib.closed_loop(EQUILIBRIUM, SELECTION, KP, KV, formulation)
    values, vectors = np.linalg.eig(A)
    left = np.linalg.inv(vectors)[int(np.argmax(values.real))]
    modal = np.abs(np.column_stack([response.q - EQUILIBRIUM, response.qd]) @ left)
    steps = int(round(window / STEP))
    return float(np.log(modal[steps] / modal[0]) / window)


def reproduce(lib: Library) -> dict:
    """Every number of the reproduction (angles in degrees)."""
    theta2 = sweep_angles()
    results = {"theta2": theta2, "condition_tol": lib.manifest["numerics"]["condition_tol"]}
    for sign in (1.0, -1.0):
        for formulation in FORMULATIONS:
            results[f"fig3_{formulation}_{'+' if sign > 0 else '-'}"] = inner_products(
                lib, theta2, np.array([0.0, sign]), formulation
            )
    for formulation in FORMULATIONS:
        re, im, n_structural, margins = poles(lib, theta2, formulation)
        results[f"poles_{formulation}"] = (re, im, n_structural)
        results[f"margin_{formulation}"] = margins
        results[f"crossings_{formulation}"] = [
            float(np.rad2deg(c)) for c in crossings(lib, theta2, margins, formulation)
        ]
        results[f"response_{formulation}"] = simulate(lib, formulation)
    results["damped_active"] = damped_active(lib, theta2)
    results["unstable_pole_at_equilibrium"] = margin(lib, EQUILIBRIUM[1], "original")
    results["growth_rate_original"] = modal_growth_rate(lib, results["response_original"], "original")
    return results


def figures(results: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    deg = np.rad2deg(results["theta2"])
    paths = []
    fig, ax = plt.subplots(figsize=(7, 4))
    labels = {
        "original": r"$\theta_e^T (J^{-1}SJ)\,\theta_e$",
        "min_norm": r"$\theta_e^T (SJ)^+(SJ)\,\theta_e$",
        "damped": r"damped: $\theta_e^T B^T(BB^T+\lambda^2I)^{-1}B\,\theta_e$ (= min-norm here)",
    }
    for formulation, style in (("original", "-"), ("min_norm", "--"), ("damped", ":")):
        ax.plot(deg, results[f"fig3_{formulation}_+"], style, label=labels[formulation])
    crossing = results["crossings_original"]
    ax.plot(
        crossing,
        np.interp(crossing, deg, results["fig3_original_+"]),
        "kx",
        ms=9,
        label="pole crossing (original)",
    )
    ax.axhline(0, color="gray", lw=0.5)
    ax.axhline(1, color="gray", lw=0.5, ls=":")
    ax.set(
        xlabel=r"$\theta_2$ (deg)",
        ylabel=r"$\theta_e^T\theta_{es}$, $\theta_e = [0, \pm 1]^T$",
        title="Figure 3: the sufficient stability test (eq. 13)",
        xlim=(-180, 180),
    )
    ax.legend()
    paths.append(_save(fig, out / "fig3_sufficient_condition.png"))
    for number, formulation in ((4, "original"), (5, "min_norm"), (8, "damped")):
        re, im, n_structural = results[f"poles_{formulation}"]
        fig, ax = plt.subplots(figsize=(7, 4))
        n = 4 - n_structural[0]
        for lo, hi, color in ((-180, -90, "tab:blue"), (-90, 90, "tab:red"), (90, 180, "tab:green")):
            rows = (deg >= lo) & (deg <= hi)
            ax.plot(
                re[rows, :n].ravel(),
                im[rows, :n].ravel(),
                ".",
                ms=2,
                color=color,
                label=rf"${lo}° \leq \theta_2 \leq {hi}°$",
            )
        ax.plot([0], [0], "kx", ms=8, label="structural zeros (x2)")
        ax.axvline(0, color="gray", lw=0.5)
        title = {
            "original": "unstable, $J^{-1}SJ$",
            "min_norm": "stable, $(SJ)^+(SJ)$",
            "damped": "damped least squares",
        }[formulation]
        ax.set(xlabel="Re", ylabel="Im", title=f"Figure {number}: root locus, {title}")
        ax.legend(fontsize=8)
        paths.append(_save(fig, out / f"fig{number}_root_locus_{formulation}.png"))
    fig, axes = plt.subplots(1, len(FORMULATIONS), figsize=(5 * len(FORMULATIONS), 4))
    for ax, formulation in zip(axes, FORMULATIONS):
        response = results[f"response_{formulation}"]
        ax.plot(response.t, np.rad2deg(response.q - EQUILIBRIUM))
        ax.set(xlabel="t (s)", ylabel=r"$\theta - \theta_{eq}$ (deg)", title=formulation)
        ax.legend([r"$\theta_1$", r"$\theta_2$"])
    fig.suptitle(r"Nonlinear closed loop from a 2 mrad perturbation of $\theta = [0°, 60°]$")
    paths.append(_save(fig, out / "fig6_time_response.png"))
    return paths


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def report(results: dict) -> str:
    original, min_norm = results["response_original"], results["response_min_norm"]
    worst_min_norm = float(np.max(results["margin_min_norm"]))
    lines = [
        "# Fisher & Mujtaba (1991), Section 6, reproduced from the generated C library",
        "",
        "Two-link arm of An & Hollerbach (Case 2): S = diag(0, 1), Kp = diag(2500, 400),",
        f"Kv = diag(300, 30), theta1 = 0, theta2 swept over [-180, 180] deg in 0.25 deg steps "
        f"({len(results['theta2'])} points, singular points removed).",
        "",
        "| claim | paper | reproduced |",
        "|---|---|---|",
        f"| original violates eq. 13 for | abs(theta2) <= 90 deg | {_violation_range(results)} |",
        "| minimum-norm satisfies eq. 13 | everywhere | "
        f"{_everywhere(results, 'min_norm', 'everywhere')}"
        f" (inner product in [{np.min(results['fig3_min_norm_+']):.3g}, "
        f"{np.max(results['fig3_min_norm_+']):.6g}]) |",
        "| original: poles cross into the right half plane at | approx. 79 deg | "
        + ", ".join(f"{c:.4f} deg" for c in results["crossings_original"])
        + " |",
        "| minimum-norm: no right-half-plane pole | for any theta2 | largest real part "
        f"{worst_min_norm:.4f} |",
        f"| damped (not in the paper): eq. 13 and no right-half-plane pole | - | "
        f"{_everywhere(results, 'damped', 'eq. 13 everywhere')}"
        f", largest real part {float(np.max(results['margin_damped'])):.4f}; lambda > 0 at "
        f"{results['damped_active']} of the {len(results['theta2'])} angles |",
        "",
        "Time domain (nonlinear closed loop, RK4, step 0.5 ms, 2 mrad on both joints from theta = [0, 60] "
        "deg):",
        "",
        f"- original: unstable pole {results['unstable_pole_at_equilibrium']:.3f} 1/s at the equilibrium; "
        "along that mode the "
        f"trajectory grows at {results['growth_rate_original']:.3f} 1/s over the first 20 ms; largest "
        "excursion "
        f"{np.max(np.abs(np.rad2deg(original.q - EQUILIBRIUM))):.1f} deg"
        + (f" (stopped: {original.stopped})" if original.stopped else "")
        + ".",
        f"- minimum-norm: selected (y) error {abs(min_norm.y_error[0]) * 1e3:.3f} mm at t = 0, "
        f"{abs(min_norm.y_error[-1]) * 1e3:.2e} mm at t = {min_norm.t[-1]:.1f} s; the joints drift along the "
        f"force-controlled x direction (no stiffness without contact) by "
        f"{np.max(np.abs(np.rad2deg(min_norm.q[-1] - EQUILIBRIUM))):.2f} deg.",
        "",
        "Figures: fig3_sufficient_condition.png, fig4_root_locus_original.png, fig5_root_locus_min_norm.png, "
        "fig6_time_response.png, fig8_root_locus_damped.png.",
    ]
    return "\n".join(lines) + "\n"


def violated(results: dict, formulation: str, tol: float) -> np.ndarray:
    """theta2 (deg) of the sweep where eq. 13 fails by more than ``tol``, for theta_e = [0, +-1]."""
    deg = np.rad2deg(results["theta2"])
    bad = np.zeros(deg.shape, dtype=bool)
    for sign in "+-":
        inner = results[f"fig3_{formulation}_{sign}"]
        bad |= (inner < -tol) | (inner > 1 + tol)
    return deg[bad]


def _everywhere(results: dict, formulation: str, claim: str) -> str:
    """``claim`` if eq. 13 holds at every angle of the sweep, else the claim with "NOT"."""
    holds = not violated(results, formulation, results["condition_tol"]).size
    return claim if holds else claim.replace("everywhere", "NOT everywhere")


def _violation_range(results: dict) -> str:
    bad = np.abs(violated(results, "original", results["condition_tol"]))
    return f"0 < abs(theta2) <= {bad.max():.2f} deg" if bad.size else "nowhere"


# ------------------------------------------------------------------ the paper's arm in contact
# Not in the paper: the same arm, gains and S against a wall normal to x (the force-controlled
# row), a spring f = f_des + Ke (x - x_eq) with Ke = diag(k, 0), from closed_loop_contact's poles.
WALL_STIFFNESS = (1e3, 1e4, 1e5, 1e6)  # N/m
FORCE_GAINS = (0.0, 1.0, 10.0)  # kf of the x row (dimensionless)


def wall(k: float) -> np.ndarray:
    return np.diag([k, 0.0])


def contact_margins(lib: Library, theta2: np.ndarray, k: float, kf: float, formulation: str) -> np.ndarray:
    gains = np.array([kf, 0.0])
    return np.array(
        [
            lib.poles_contact(q, SELECTION, KP, KV, gains, wall(k), formulation)[3]
            for q in configurations(theta2)
        ]
    )


def contact_crossings(
    lib: Library, theta2: np.ndarray, margins: np.ndarray, k: float, kf: float, formulation: str, tol: float
) -> list[float]:
    """theta2 (rad) where the contact margin goes from <= tol to > tol (or back), bisected to
    1e-10 rad. ``tol`` keeps an undamped pole's rounding (Re ~ 1e-14) from counting as a change."""

    def unstable(t):
        return contact_margins(lib, np.array([t]), k, kf, formulation)[0] > tol

    flags = margins > tol
    found = []
    for i in np.nonzero(flags[:-1] != flags[1:])[0]:
        a, b = theta2[i], theta2[i + 1]
        if abs(b - a) > 1e-2:  # across a removed singular point
            continue
        side = unstable(a)
        while b - a > 1e-10:
            mid = 0.5 * (a + b)
            if unstable(mid) == side:
                a = mid
            else:
                b = mid
        found.append(0.5 * (a + b))
    return found


def wall_mode_rate(lib: Library, theta2: float, formulation: str) -> float:
    """The stiff-wall limit of the wall mode's real part, by first-order perturbation: for
    k -> infinity the mode is phi = M^-1 J_x^T (J_x the x row of J) at frequency ~ sqrt(k J_x M^-1
    J_x^T), and the damping -Kv T adds -phi^T Kv T phi / (2 phi^T M phi) to its real part,
    independent of k and kf. Its sign is that of the Kv-weighted form of eq. 13 along phi."""
    q = np.array([THETA1, theta2])
    M, J = lib.inertia(q), lib.jacobian(q)
    T = (
        np.linalg.solve(J, SELECTION @ J)
        if formulation == "original"
        else np.linalg.pinv(SELECTION @ J) @ (SELECTION @ J)
    )
    phi = np.linalg.solve(M, J[0])
    return float(-(phi @ (KV * (T @ phi))) / (2 * phi @ M @ phi))


def reproduce_contact(lib: Library) -> dict:
    theta2 = sweep_angles()
    # 1e-9 of the largest pole: far above an undamped pole's rounding, far below any rate of interest
    out = {"theta2": theta2, "free": {f: poles(lib, theta2, f)[3] for f in FORMULATIONS}, "rows": []}
    for k in WALL_STIFFNESS:
        for kf in FORCE_GAINS:
            row = {"k": k, "kf": kf}
            for formulation in FORMULATIONS:
                margins = contact_margins(lib, theta2, k, kf, formulation)
                tol = 1e-9 * max(1.0, float(np.max(np.abs(margins))))
                row[formulation] = {
                    "margins": margins,
                    "tol": tol,
                    "crossings": [
                        float(np.rad2deg(c))
                        for c in contact_crossings(lib, theta2, margins, k, kf, formulation, tol)
                    ],
                    "unstable_fraction": float(np.mean(margins > tol)),
                    "largest": float(np.max(margins)),
                    "at_largest": float(np.rad2deg(theta2[np.argmax(margins)])),
                    "at_60": float(contact_margins(lib, np.deg2rad([60.0]), k, kf, formulation)[0]),
                }
            out["rows"].append(row)
    out["limit_60"] = {f: wall_mode_rate(lib, np.deg2rad(60.0), f) for f in FORMULATIONS}
    return out


def contact_figure(results: dict, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    deg = np.rad2deg(results["theta2"])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, formulation in zip(axes, FORMULATIONS):
        ax.plot(deg, results["free"][formulation], "k--", lw=1, label="free space (paper)")
        for row in results["rows"]:
            if row["kf"] == 1.0:
                ax.plot(deg, row[formulation]["margins"], lw=1, label=f"wall k = {row['k']:.0e} N/m")
        for x in (-90, 90):
            ax.axvline(x, color="gray", lw=0.5, ls=":")
        for x in (-79.68, 79.68):
            ax.axvline(x, color="tab:red", lw=0.5, ls=":")
        ax.axhline(0, color="gray", lw=0.5)
        ax.set(
            xlabel=r"$\theta_2$ (deg)",
            title=f"{formulation}: largest real part of the poles, kf = 1",
            xlim=(-180, 180),
        )
    axes[0].set_ylabel("margin (1/s); > 0 unstable")
    axes[0].legend(fontsize=7)
    fig.suptitle(
        "An & Hollerbach arm in contact with a wall normal to x (dotted: 79.68 deg free-space crossing, "
        "90 deg eq. 13 limit)",
        fontsize=9,
    )
    return _save(fig, out / "fig7_contact_margin.png")


def contact_report(results: dict) -> str:
    lines = [
        "## In contact with a wall (not in the paper)",
        "",
        "Same arm, gains and S; a wall normal to x, f = f_des + Ke (x - x_eq), Ke = diag(k, 0); kf on the x "
        "row. "
        "Margin = largest real part of poles_contact (1/s); a pole counts as unstable above 1e-9 of the "
        "largest "
        "margin of its sweep (an undamped pole's rounding is ~1e-14).",
        "",
        "| k (N/m) | kf | original: unstable for theta2 in | original margin at 60 deg | "
        "min-norm: largest margin (at theta2) | min-norm margin at 60 deg |",
        "|---|---|---|---|---|---|",
    ]
    for row in results["rows"]:
        o, m = row["original"], row["min_norm"]
        cross = sorted(abs(c) for c in o["crossings"])
        where = (
            f"0 < abs(theta2) < {cross[-1]:.6f} deg"
            if cross
            else ("nowhere" if o["unstable_fraction"] == 0 else "?")
        )
        lines.append(
            f"| {row['k']:.0e} | {row['kf']:g} | {where} ({100 * o['unstable_fraction']:.1f} % of the "
            "sweep) | "
            f"{o['at_60']:.3f} | {m['largest']:.2e} ({m['at_largest']:.2f} deg) | {m['at_60']:.3f} |"
        )
    lim = results["limit_60"]
    lines += [
        "",
        "Free space (paper): the original is unstable for 0 < abs(theta2) < 79.68 deg and violates eq. 13 "
        "for "
        "abs(theta2) <= 90 deg; the minimum-norm formulation is stable everywhere.",
        "",
        f"Stiff-wall limit of the wall mode at theta2 = 60 deg (first-order perturbation, "
        f"-phi^T Kv T phi / (2 phi^T M phi), phi = M^-1 J_x^T): original {lim['original']:.3f} 1/s, "
        f"min-norm {lim['min_norm']:.3f} 1/s, independent of k and kf. Figure: fig7_contact_margin.png.",
    ]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ the sampled loop (issue 21)
# The same arm against the same wall, the loop a controller at 1 kHz runs (poles_sampled: the
# plant under zero-order hold, the law sampled, gravity and J^T f_des held, delay 0 or 1): the
# stiffness intervals in which it is stable, beside the continuous loop's (poles_contact).
RATE = 1e3  # Hz
PERIOD = 1.0 / RATE
DELAYS = (0, 1)
SAMPLED_FORMULATIONS = ("original", "min_norm")
F_DES = np.array([10.0, 0.0])  # N, pressing on the wall (S f_des = 0)
K_GRID = np.logspace(2, 7, 51)  # N/m, 10 per decade
K_REL_WIDTH = 1e-3  # every boundary bisected (in log k) until its bracket is this narrow
# |radius - 1| <= MARGINAL is "marginal", counted as NOT stable (an undamped mode does not decay).
# The radius's rounding is ~kappa u (u = 1.1e-16, kappa < 1e3 for these 4..6-state loops), far
# below 1e-9; a radius 1e-9 from 1 is a rate of 1e-6 1/s at 1 kHz (a time constant of 12 days),
# far below any rate of interest. The continuous verdict uses the same rate: margin < -1e-6 1/s.
MARGINAL = 1e-9
MARGINAL_RATE = MARGINAL * RATE
THETA2_GRID = np.arange(5.0, 180.0, 5.0)  # deg; 90 (both formulations at best marginal) included
SWEEP_KF = 1.0  # the theta2 sweep's force gain (x row)
KF_VALUES = (0.0, 0.5, 1.0, 2.0, 5.0)
KF_THETA2 = (30.0, 60.0, 85.0, 120.0, 150.0)  # deg


def _queries(theta2_deg) -> np.ndarray:
    return configurations(np.deg2rad(np.asarray(theta2_deg, float)))


def sampled_radius(
    lib: Library, theta2_deg, k: float, kf: float, formulation: str, delay: int, period=PERIOD, **remedies
):
    """The sampled loop's radius at each theta2 (deg) against Ke = diag(k, 0), one batch call."""
    _, _, _, _, radius, status = lib.poles_sampled_batch(
        _queries(theta2_deg),
        SELECTION,
        KP,
        KV,
        np.array([kf, 0.0]),
        wall(k),
        formulation,
        period,
        delay,
        f_des=F_DES,
        **remedies,
    )
    if np.any(status != 0):
        raise HybridgenError("poles_sampled_batch", int(status[status != 0][0]), "sweep", f"at k = {k:g} N/m")
    return radius


def continuous_margin(lib: Library, theta2_deg, k: float, kf: float, formulation: str) -> np.ndarray:
    return contact_margins(lib, np.deg2rad(np.atleast_1d(np.asarray(theta2_deg, float))), k, kf, formulation)


def stable_sampled(radius) -> np.ndarray:
    return np.asarray(radius) < 1.0 - MARGINAL


def stable_continuous(margin) -> np.ndarray:
    return np.asarray(margin) < -MARGINAL_RATE


def intervals(stable_at, count: int, grid=K_GRID, rel_width: float = K_REL_WIDTH) -> list[list[tuple]]:
    """Per case (0 .. count-1), the stiffness intervals [(lo, hi), ...] where it is stable.

    ``stable_at(k, cases)`` -> bool per case at stiffness k. The grid is evaluated for every case
    at once; between two grid points whose verdicts differ the boundary is bisected (geometric
    midpoint) until hi / lo - 1 <= rel_width, and reported as the bracket's end on the stable
    side, so every reported end is a stiffness where the loop was found stable. An interval that
    reaches the grid's end is reported with that end (grid[0] or grid[-1]). Stability need not be
    monotone in k: every change between neighbours of the grid is a boundary (a stable or
    unstable island narrower than one grid step, 26 %, can be missed)."""
    every = np.arange(count)
    flags = np.array([stable_at(k, every) for k in grid])  # (len(grid), count)
    out = []
    for case in range(count):
        column, found, start = flags[:, case], [], None
        for i, ok in enumerate(column):
            if ok and start is None:
                start = grid[0] if i == 0 else _boundary(stable_at, case, grid[i - 1], grid[i], rel_width)[1]
            if start is not None and (not ok or i == len(grid) - 1):
                end = grid[-1] if ok else _boundary(stable_at, case, grid[i - 1], grid[i], rel_width)[0]
                found.append((float(start), float(end)))
                start = None
        out.append(found)
    return out


def _boundary(stable_at, case: int, lo: float, hi: float, rel_width: float) -> tuple[float, float]:
    """Bisect [lo, hi] (verdicts differ at its ends) to a bracket hi / lo - 1 <= rel_width."""
    at_lo = bool(stable_at(lo, np.array([case]))[0])
    while hi / lo - 1 > rel_width:
        mid = float(np.sqrt(lo * hi))
        if bool(stable_at(mid, np.array([case]))[0]) == at_lo:
            lo = mid
        else:
            hi = mid
    return lo, hi


def brackets(stable_at, case: int, grid=K_GRID, rel_width: float = K_REL_WIDTH) -> list[tuple[float, float]]:
    """Every boundary of one case as its final bisection bracket (lo, hi): the verdicts at lo and
    hi differ (for the tests: the reference's radius on both sides)."""
    column = [bool(stable_at(k, np.array([case]))[0]) for k in grid]
    return [
        _boundary(stable_at, case, grid[i], grid[i + 1], rel_width)
        for i in range(len(grid) - 1)
        if column[i] != column[i + 1]
    ]


def sampled_predicate(lib: Library, theta2_deg, kf, formulation: str, delay: int, period=PERIOD, **remedies):
    """stable_at(k, cases) for the sampled loop; kf one value or one per case."""
    theta2_deg = np.asarray(theta2_deg, float)
    kf = np.broadcast_to(np.asarray(kf, float), theta2_deg.shape)

    def stable_at(k, cases):
        out = np.zeros(len(cases), dtype=bool)
        for value in np.unique(kf[cases]):  # one batch call per force gain
            pick = cases[kf[cases] == value]
            out[np.isin(cases, pick)] = stable_sampled(
                sampled_radius(lib, theta2_deg[pick], k, value, formulation, delay, period, **remedies)
            )
        return out

    return stable_at


def continuous_predicate(lib: Library, theta2_deg, kf, formulation: str):
    theta2_deg = np.asarray(theta2_deg, float)
    kf = np.broadcast_to(np.asarray(kf, float), theta2_deg.shape)

    def stable_at(k, cases):
        return np.array(
            [
                bool(stable_continuous(continuous_margin(lib, theta2_deg[c], k, kf[c], formulation))[0])
                for c in cases
            ]
        )

    return stable_at


def _log_measure(found: list[tuple]) -> float:
    return float(sum(np.log10(hi / lo) for lo, hi in found))


def disagreement(sampled: list[tuple], continuous: list[tuple]) -> tuple[float, float]:
    """Decades of log k in [1e2, 1e7] where the continuous loop is stable and the sampled one not,
    and the reverse."""
    points = np.logspace(2, 7, 5001)  # 1/1000 decade: finer than any reported width matters here

    def inside(found):
        return np.any(
            [(points >= lo) & (points <= hi) for lo, hi in found] or [np.zeros_like(points, bool)], axis=0
        )

    s, c = inside(sampled), inside(continuous)
    step = 5.0 / (len(points) - 1)
    return float(np.sum(c & ~s) * step), float(np.sum(s & ~c) * step)


# The rule of thumb: the sampled force feedback kf k, held over a period and applied d periods
# late, acts like a stiffness delayed by (d + 1/2) T, i.e. a negative damping kf k (d + 1/2) T,
# against the wall mode's only damping, what it borrows from Kv T (the stiff-wall limit rate
# sigma = -wall_mode_rate): stable while kf k < 2 m_x sigma / ((d + 1/2) T). Checked against the
# intervals at these angles and rates (min_norm, kf = 1).
RULE_THETA2 = (15.0, 30.0, 60.0, 85.0, 120.0, 150.0)
RULE_RATES = (250.0, 1e3, 4e3)  # Hz


def force_gain_rule(lib: Library, theta2_deg: float, delay: int, period: float = PERIOD) -> float:
    """2 m_x sigma / ((d + 1/2) T) (N/m): the largest kf k the rule of thumb allows."""
    sigma = -wall_mode_rate(lib, np.deg2rad(theta2_deg), "min_norm")
    return float(2 * effective_mass(lib, [theta2_deg])[0] * sigma / ((delay + 0.5) * period))


def reproduce_rule(lib: Library) -> list[tuple]:
    """(rate, theta2, delay, the sampled upper boundary of kf k with kf = 1, the rule's)."""
    rows = []
    for rate in RULE_RATES:
        for delay in DELAYS:
            found = intervals(
                sampled_predicate(lib, RULE_THETA2, 1.0, "min_norm", delay, 1.0 / rate), len(RULE_THETA2)
            )
            for t, f in zip(RULE_THETA2, found):
                upper = f[0][1] if len(f) == 1 and f[0][0] == K_GRID[0] else float("nan")
                rows.append((rate, t, delay, upper, force_gain_rule(lib, t, delay, 1.0 / rate)))
    return rows


def reproduce_sampled(lib: Library) -> dict:
    """The stable stiffness intervals at 1 kHz, delay 0 and 1, as a function of theta2 (kf = 1) and
    of kf (a few theta2), beside the continuous loop's, on the same grid."""

    def verdicts(angles, kfs) -> dict:
        """(loop, formulation) -> intervals, the loop "continuous" or a delay, on these cases."""
        table = {}
        for formulation in SAMPLED_FORMULATIONS:
            table[("continuous", formulation)] = intervals(
                continuous_predicate(lib, angles, kfs, formulation), len(angles)
            )
            for delay in DELAYS:
                table[(delay, formulation)] = intervals(
                    sampled_predicate(lib, angles, kfs, formulation, delay), len(angles)
                )
        return table

    # the kf table: every (kf, theta2) pair is one case
    pairs = [(kf, t) for kf in KF_VALUES for t in KF_THETA2]
    out = {
        "theta2": THETA2_GRID,
        "sweep": verdicts(THETA2_GRID, SWEEP_KF),
        "kf": verdicts(np.array([p[1] for p in pairs]), np.array([p[0] for p in pairs])),
        "kf_cases": pairs,
    }
    out["rule"] = reproduce_rule(lib)
    return out


# The remedy study: min_norm, 1 kHz, delay 1, against k = 1e5 and 1e6 N/m, theta2 in [15, 165] deg.
REMEDY_STIFFNESS = (1e5, 1e6)  # N/m
REMEDY_DELAY = 1
REMEDY_THETA2 = np.arange(15.0, 165.0 + 1e-9, 2.5)  # deg
REMEDY_KD = (0.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0)  # N s/m, x row
REMEDY_TAU_F = (0.0, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2)  # s (0: no filter)
REMEDY_KF = (0.0, 0.05, 0.1, 0.25, 0.5, 1.0)


def effective_mass(lib: Library, theta2_deg) -> np.ndarray:
    """m_x = 1 / (J_x M^-1 J_x^T): the arm's mass seen along the wall normal (kg)."""
    out = []
    for q in _queries(np.atleast_1d(theta2_deg)):
        M, J = lib.inertia(q), lib.jacobian(q)
        out.append(1.0 / (J[0] @ np.linalg.solve(M, J[0])))
    return np.array(out)


def reproduce_remedies(lib: Library) -> dict:
    """The worst radius over REMEDY_THETA2 for every (kf, tau_f, kd) of the grid and each k."""
    worst = {}
    for kf in REMEDY_KF:
        for tau_f in REMEDY_TAU_F:
            for kd in REMEDY_KD:
                for k in REMEDY_STIFFNESS:
                    r = sampled_radius(
                        lib,
                        REMEDY_THETA2,
                        k,
                        kf,
                        "min_norm",
                        REMEDY_DELAY,
                        kd=np.array([kd, 0.0]),
                        tau_f=tau_f,
                    )
                    i = int(np.argmax(r))
                    worst[(kf, tau_f, kd, k)] = (float(r[i]), float(REMEDY_THETA2[i]))
    mass = effective_mass(lib, REMEDY_THETA2)
    return {
        "worst": worst,
        "mass_min": float(mass.min()),
        "mass_min_at": float(REMEDY_THETA2[np.argmin(mass)]),
    }


def remedy_settings(remedies: dict) -> list[tuple]:
    """(kf, tau_f, kd, worst radius over both k and theta2, at k, at theta2) of every setting that
    is stable against both stiffnesses over the whole theta2 range."""
    found = []
    for kf in REMEDY_KF:
        for tau_f in REMEDY_TAU_F:
            for kd in REMEDY_KD:
                cases = [(remedies["worst"][(kf, tau_f, kd, k)], k) for k in REMEDY_STIFFNESS]
                (radius, theta2), k = max(cases, key=lambda c: c[0][0])
                if stable_sampled(radius):
                    found.append((kf, tau_f, kd, radius, k, theta2))
    return found


def format_k(k: float) -> str:
    """1e2, 3.42e4: a stiffness in the table's short form (3 significant digits)."""
    mantissa, exponent = f"{k:.2e}".split("e")
    mantissa = mantissa.rstrip("0").rstrip(".")
    return f"{mantissa}e{int(exponent)}"


def format_intervals(found: list[tuple]) -> str:
    return ", ".join(f"{format_k(lo)}–{format_k(hi)}" for lo, hi in found) or "none"


def sampled_summary(results: dict) -> list[str]:
    """One line per (formulation, delay): the command's printed summary."""
    lines = []
    angles = results["theta2"]
    show = [i for i, t in enumerate(angles) if t in (30.0, 60.0, 90.0, 120.0, 150.0)]
    for formulation in SAMPLED_FORMULATIONS:
        for delay in DELAYS:
            found = results["sweep"][(delay, formulation)]
            worse = [
                disagreement(s, c)[0] for s, c in zip(found, results["sweep"][("continuous", formulation)])
            ]
            lines.append(
                f"{RATE:g} Hz, delay {delay}, {formulation} (kf = {SWEEP_KF:g}): stable k (N/m) "
                + "; ".join(f"theta2 {angles[i]:g}: {format_intervals(found[i])}" for i in show)
                + f"; continuous-stable but sampled-unstable over {np.mean(worse):.2f} of the 5 decades on "
                f"average (worst {max(worse):.2f} at theta2 = {angles[int(np.argmax(worse))]:g})"
            )
    return lines


def sampled_report(results: dict, remedies: dict) -> str:
    angles = results["theta2"]
    columns = [("continuous", f) for f in SAMPLED_FORMULATIONS]
    columns = [columns[0], (0, "original"), (1, "original"), columns[1], (0, "min_norm"), (1, "min_norm")]

    def name(key):
        when, formulation = key
        return f"{formulation} {'continuous' if when == 'continuous' else f'd = {when}'}"

    lines = [
        "## The sampled loop at 1 kHz (not in the paper; issue 21)",
        "",
        f"Same arm, gains, S and wall, f_des = [{F_DES[0]:g}, 0] N, kf on the x row; the loop a controller "
        f"at {RATE:g} Hz runs (poles_sampled: zero-order hold, gravity and J^T f_des held, delay d periods) "
        "beside the continuous one (poles_contact). Stable: radius < 1 - 1e-9 (sampled), margin < -1e-6 1/s "
        "(continuous); within those of the boundary (an undamped mode, e.g. at theta2 = 90 deg) counts as "
        f"not stable. Stiffness grid {format_k(K_GRID[0])} .. {format_k(K_GRID[-1])} N/m, 10 points per "
        "decade, "
        f"every change of verdict bisected to {K_REL_WIDTH:.0e} relative; an interval ending at 1e2 or 1e7 "
        "reaches the grid's end. Intervals in N/m.",
        "",
        f"### Stable stiffness against theta2 (kf = {SWEEP_KF:g})",
        "",
        "| theta2 (deg) | " + " | ".join(name(c) for c in columns) + " |",
        "|---" * (len(columns) + 1) + "|",
    ]
    for i, t in enumerate(angles):
        cells = [format_intervals(results["sweep"][c][i]) for c in columns]
        lines.append(f"| {t:g} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Where they disagree (decades of k in [1e2, 1e7]; continuous stable and sampled not / the reverse), "
        "over the theta2 rows:",
        "",
        "| formulation, delay | mean | worst (theta2) | reverse: mean | reverse: worst (theta2) |",
        "|---|---|---|---|---|",
    ]
    for formulation in SAMPLED_FORMULATIONS:
        for delay in DELAYS:
            d = np.array(
                [
                    disagreement(s, c)
                    for s, c in zip(
                        results["sweep"][(delay, formulation)], results["sweep"][("continuous", formulation)]
                    )
                ]
            )
            lines.append(
                f"| {formulation}, d = {delay} | {d[:, 0].mean():.2f} | {d[:, 0].max():.2f} "
                f"({angles[int(np.argmax(d[:, 0]))]:g}) | {d[:, 1].mean():.2f} | {d[:, 1].max():.2f} "
                f"({angles[int(np.argmax(d[:, 1]))]:g}) |"
            )
    lines += [
        "",
        "### Stable stiffness against kf",
        "",
        "| kf | theta2 (deg) | " + " | ".join(name(c) for c in columns) + " |",
        "|---" * (len(columns) + 2) + "|",
    ]
    for i, (kf, t) in enumerate(results["kf_cases"]):
        cells = [format_intervals(results["kf"][c][i]) for c in columns]
        lines.append(f"| {kf:g} | {t:g} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "### A rule of thumb for kf, k and the rate (min_norm, kf = 1)",
        "",
        "The sampled force feedback kf k, held for a period and applied d periods late, acts like a "
        "stiffness delayed by (d + 1/2) T: a negative damping kf k (d + 1/2) T against the wall mode's only "
        "damping, what it borrows from Kv T (sigma = -(stiff-wall limit rate), m_x = 1 / (J_x M^-1 J_x^T)). "
        "Stable while kf k < 2 m_x sigma / ((d + 1/2) T):",
        "",
        "| rate (Hz) | theta2 (deg) | delay | upper boundary of kf k (sampled) | rule | ratio |",
        "|---|---|---|---|---|---|",
    ]
    for rate, t, delay, upper, rule in results["rule"]:
        shown, ratio = (
            (format_k(upper), f"{upper / rule:.3f}") if np.isfinite(upper) else ("no interval from 1e2", "-")
        )
        lines.append(f"| {rate:g} | {t:g} | {delay} | {shown} | {format_k(rule)} | {ratio} |")
    lines += ["", *remedy_report(remedies), "", "Figure: fig9_sampled_intervals.png."]
    return "\n".join(lines) + "\n"


def remedy_report(remedies: dict) -> list[str]:
    found = remedy_settings(remedies)
    kd_bound = remedies["mass_min"] / PERIOD
    lines = [
        f"### Remedies: min_norm against k = {format_k(REMEDY_STIFFNESS[0])} and "
        f"{format_k(REMEDY_STIFFNESS[1])} N/m, {RATE:g} Hz, delay {REMEDY_DELAY}, theta2 in "
        f"[{REMEDY_THETA2[0]:g}, {REMEDY_THETA2[-1]:g}] deg",
        "",
        f"Grid (sampled analysis only, theta2 every {REMEDY_THETA2[1] - REMEDY_THETA2[0]:g} deg): "
        "kd (N s/m, x "
        f"row) in {', '.join(f'{v:g}' for v in REMEDY_KD)}; tau_f (ms) in "
        f"{', '.join(f'{1e3 * v:g}' for v in REMEDY_TAU_F)}; kf in {', '.join(f'{v:g}' for v in REMEDY_KF)}. "
        "Worst radius over theta2 for each k; a setting works when both are < 1 - 1e-9.",
        "",
        "| kf | tau_f (ms) | kd that work against both | best worst radius, rate (kd; k, theta2) | "
        f"kd that work against {format_k(REMEDY_STIFFNESS[0])} only |",
        "|---|---|---|---|---|",
    ]
    rows = []
    for kf in REMEDY_KF:
        for tau_f in REMEDY_TAU_F:
            both = [s for s in found if s[0] == kf and s[1] == tau_f]
            low = [
                kd
                for kd in REMEDY_KD
                if stable_sampled(remedies["worst"][(kf, tau_f, kd, REMEDY_STIFFNESS[0])][0])
                and not any(s[2] == kd for s in both)
            ]
            best = min(both, key=lambda s: s[3]) if both else None
            cells = (
                ", ".join(f"{s[2]:g}" for s in both) or "none",
                f"{best[3]:.5f}, {np.log(best[3]) / PERIOD:.2f} 1/s "
                f"({best[2]:g}; {format_k(best[4])}, {best[5]:g})"
                if best
                else "-",
                ", ".join(f"{v:g}" for v in low) or "-",
            )
            if rows and rows[-1][0] == kf and rows[-1][2:] == list(cells):  # same verdicts: one row
                rows[-1][1].append(tau_f)
            else:
                rows.append([kf, [tau_f], *cells])
    for kf, taus, *cells in rows:
        span = f"{1e3 * taus[0]:g}" + (f"–{1e3 * taus[-1]:g}" if len(taus) > 1 else "")
        lines.append(f"| {kf:g} | {span} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"Consecutive tau_f with the same verdicts share a row. {len(found)} of the "
        f"{len(REMEDY_KF) * len(REMEDY_TAU_F) * len(REMEDY_KD)} settings work against both. "
        f"The damping is bounded: with one period of delay a damper alone on the mass m_x seen along the "
        f"normal is v_(k+1) = v_k - (kd T / m_x) v_(k-1), stable iff kd T / m_x < 1, i.e. kd < "
        f"{kd_bound:.0f} N s/m here (m_x = {remedies['mass_min']:.3f} kg at theta2 = "
        f"{remedies['mass_min_at']:g} "
        "deg, the lightest); the wall's spring lowers that bound further.",
    ]
    return lines


def sampled_figure(results: dict, out: Path) -> Path:
    """theta2 against log k: the stable stiffness intervals shaded per formulation and delay, the
    continuous loop's stable region outlined."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    angles = results["theta2"]
    width = float(angles[1] - angles[0])
    fig, axes = plt.subplots(1, len(SAMPLED_FORMULATIONS), figsize=(11, 4.2), sharey=True)
    for ax, formulation in zip(axes, SAMPLED_FORMULATIONS):
        for key, style in (
            ((0, formulation), dict(color="tab:blue", alpha=0.35, label="stable at 1 kHz, delay 0")),
            ((1, formulation), dict(color="tab:orange", alpha=0.6, label="stable at 1 kHz, delay 1")),
            (
                ("continuous", formulation),
                dict(fill=False, edgecolor="k", lw=0.6, label="stable in continuous time"),
            ),
        ):
            labelled = False
            for t, found in zip(angles, results["sweep"][key]):
                for lo, hi in found:
                    ax.bar(
                        t,
                        hi - lo,
                        bottom=lo,
                        width=width * (1.0 if key[0] == "continuous" else 0.8),
                        **{**style, "label": None if labelled else style["label"]},
                    )
                    labelled = True
        ax.set_yscale("log")
        ax.set(
            xlabel=r"$\theta_2$ (deg)",
            title=f"{formulation}, kf = {SWEEP_KF:g}, f_des = {F_DES[0]:g} N",
            xlim=(0, 180),
            ylim=(K_GRID[0], K_GRID[-1]),
        )
    axes[0].set_ylabel("wall stiffness k (N/m)")
    axes[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(
        "An & Hollerbach arm against a wall normal to x: stable stiffness intervals, sampled at 1 kHz "
        "beside continuous time",
        fontsize=9,
    )
    return _save(fig, out / "fig9_sampled_intervals.png")
