"""The wall results of docs/certify.md: each certified map of `hybridgen certify an_hollerbach_2r
--stiffness 1e3:1e6 --kf 1,0` beside the C library's sampled contact margin (paper.contact_margins,
the largest real part of poles_contact's poles, 1/s) on a grid of theta2 x log10 k, and the figure
docs/certify/wall_<formulation>.png (the boxes, with the margin's contours over them).

    .venv/bin/python docs/certify/wall.py OUT [OUT ...]      (OUT: a certify run's output folder)

For each run it prints the grid points in boxes of each status (undecided split by why) and the
range of the margin there (a stable box must hold only margins < 0, an unstable one only > 0),
then, by bands of the margin, the share of the points certified and refuted, and for each box
undecided at the minimum width whether the margin changes sign in it. A run of the
sampled loop (`--rate HZ --delay D`) is compared with poles_sampled's rate ln(radius) / T
(1/s) instead, and its figure is wall_<formulation>_sampled.png.
The grid: theta2 from 1 to 179 deg in 0.5 deg steps, k at 61 geometric steps over [1e3, 1e6]."""

from __future__ import annotations

import json
import math
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from hybridgen import load
from hybridgen.analysis import certify, paper
from hybridgen.kit import build

ROOT = Path(__file__).resolve().parents[2]
ARM = "an_hollerbach_2r"
THETA2 = np.deg2rad(np.arange(1.0, 179.0 + 1e-9, 0.5))
K = np.geomspace(1e3, 1e6, 61)
LEVELS = (-1.0, -0.1, -0.01, 0.01, 0.1, 1.0)  # 1/s; not 0: at 90 deg it is rounding noise


def library(tmp: Path):
    folder = tmp / ARM
    shutil.copytree(ROOT / "generated" / ARM, folder)
    build.compile_library(folder, ARM)
    return load(folder)


def grid_status(boxes: list[dict]) -> np.ndarray:
    """The status of each grid point (theta2 x k): the box holding it ('' if none); a point on
    the face of two boxes takes the later one (both claims hold on closed boxes)."""
    out = np.full((len(THETA2), len(K)), "", dtype=object)
    for box in boxes:
        t = slice(np.searchsorted(THETA2, box["lower"][0]), np.searchsorted(THETA2, box["upper"][0], "right"))
        k = slice(np.searchsorted(K, box["k"][0]), np.searchsorted(K, box["k"][1], "right"))
        label = box["status"]
        if label == "undecided":
            label += (
                " (not reached)" if box.get("reason", "").startswith("not reached") else " (proof failed)"
            )
        out[t, k] = label
    return out


def sampled_rates(lib, summary: dict, theta2=THETA2, ks=K) -> np.ndarray:
    """ln(radius) / T of the C library's poles_sampled (1/s) on a grid (theta2 x k; the figure's
    by default), at the run's rate and delay."""
    S, period = np.diag(summary["selection"]), 1.0 / summary["rate"]
    kp, kv, kf = (np.array(summary[key]) for key in ("kp", "kv", "kf"))
    out = np.empty((len(theta2), len(ks)))
    for i, t in enumerate(theta2):
        for j, k in enumerate(ks):
            Ke = np.diag([k, 0.0])
            radius = lib.poles_sampled(
                np.array([0.0, t]), S, kp, kv, kf, Ke, summary["formulation"], period, summary["delay"]
            )[4]
            out[i, j] = math.log(radius) / period
    return out


def margins_on(lib, summary: dict, theta2, ks) -> np.ndarray:
    """The library's margin (continuous) or rate (sampled), 1/s, on a grid theta2 x k."""
    if summary.get("loop") == "sampled":
        return sampled_rates(lib, summary, theta2, ks)
    kf = summary["kf"][0]
    return np.column_stack([paper.contact_margins(lib, theta2, k, kf, summary["formulation"]) for k in ks])


def undecided_boxes(lib, summary: dict, n: int = 15) -> None:
    """Where each box whose proof failed at the minimum width lies: the library's margin on an
    n x n grid of it (theta2 even, k geometric) changing sign (the box holds the margin's zero),
    or, if not, how near 0 it comes."""
    failed = [
        b for b in summary["boxes"] if b["status"] == "undecided" and "not reached" not in b.get("reason", "")
    ]
    if not failed:
        return
    straddling, nearest = 0, []
    for box in failed:
        m = margins_on(
            lib, summary, np.linspace(box["lower"][0], box["upper"][0], n), np.geomspace(*box["k"], n)
        )
        if m.min() < 0 < m.max():
            straddling += 1
        else:
            nearest.append(float(np.abs(m).min()))
    print(
        f"Undecided at the minimum width: {len(failed)} boxes; the library's margin changes sign on "
        f"an {n} x {n} grid of {straddling} of them"
        + (f"; in the others it comes within {max(nearest):.3g} 1/s of 0 (at most)" if nearest else "")
    )
    print()


def figure(summary: dict, margins: np.ndarray, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Patch, Rectangle

    fig, ax = plt.subplots(figsize=(9, 5))
    patches, colours = [], []
    for box in summary["boxes"]:
        x0, x1 = (math.degrees(v) for v in (box["lower"][0], box["upper"][0]))
        y0, y1 = (math.log10(v) for v in box["k"])
        patches.append(Rectangle((x0, y0), x1 - x0, y1 - y0))
        colours.append(certify.COLOURS[box["status"]])
    ax.add_collection(PatchCollection(patches, facecolors=colours, edgecolors="none"))
    lines = ax.contour(np.rad2deg(THETA2), np.log10(K), margins.T, levels=LEVELS, colors="k", linewidths=0.6)
    ax.clabel(lines, fmt="%g", fontsize=7)
    ax.set(xlim=(1, 179), ylim=(3, 6), xlabel="q2 (theta2), deg", ylabel="log10 k (N/m)")
    ax.legend(
        handles=[Patch(color=c, label=s) for s, c in certify.COLOURS.items()], loc="upper right", fontsize=8
    )
    share = summary["fractions"]
    ax.set_title(
        f"{ARM}, {summary['formulation']}, wall K_e = diag(k, 0): {100 * share['stable']:.1f} % stable, "
        f"{100 * share['unstable']:.1f} % unstable; contours: the library's "
        + (
            f"\nrate ln(radius)/T (1/s) sampled at {summary['rate']:g} Hz, delay {summary['delay']}"
            if summary.get("loop") == "sampled"
            else "margin (1/s)"
        ),
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(outs: list[str]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        lib = library(Path(tmp))
        for out in outs:
            summary = json.loads((Path(out) / "certify.json").read_text())
            formulation = summary["formulation"]
            sampled = summary.get("loop") == "sampled"
            margins = margins_on(lib, summary, THETA2, K)
            status = grid_status(summary["boxes"])
            print(f"## {formulation} ({out}): {status.size} grid points")
            print("| status | points | margin min | margin max |")
            print("|---|---|---|---|")
            for label in sorted(set(status.flat)):
                m = margins[status == label]
                print(f"| {label or 'none'} | {m.size} | {m.min():.3g} | {m.max():.3g} |")
            print()
            print("| margin (1/s) | points | in stable boxes | in unstable boxes |")
            print("|---|---|---|---|")
            for lo, hi in (
                (-math.inf, -1),
                (-1, -0.1),
                (-0.1, -0.01),
                (-0.01, 0.01),
                (0.01, 0.1),
                (0.1, 1),
                (1, math.inf),
            ):
                inside = (margins >= lo) & (margins < hi)
                n = int(inside.sum())
                if n:
                    stable, unstable = ((status[inside] == s).mean() for s in ("stable", "unstable"))
                    print(f"| [{lo:g}, {hi:g}) | {n} | {100 * stable:.1f} % | {100 * unstable:.1f} % |")
            print()
            undecided_boxes(lib, summary)
            name = f"wall_{formulation}_sampled.png" if sampled else f"wall_{formulation}.png"
            figure(summary, margins, Path(__file__).parent / name)


if __name__ == "__main__":
    main(sys.argv[1:])
