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
