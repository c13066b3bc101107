"""The table of docs/tune.md, "Against the project's defaults": the worst sampled radius of every
gain set the project uses on an arm today, beside the tuned gains', on a `hybridgen tune` run's
independent sample: the same configurations (the seed's stream 1), selections and stiffness grid
(twice the search's, refined around the worst) as its report's evidence, by tune's own evaluator
(hybridgen.analysis.tune.evaluate). Bundled arms, the committed kit of generated/<arm>.

    .venv/bin/python docs/tune/defaults.py OUT      (OUT: the output folder of a tune run)

Each default is taken from where it is stated: `stability`'s (stability.KP, KV), the contact
scenarios' (their setups), `safety`'s (safety.gains, where the arm has a scenario) and the
example's (examples/control_loop, built against the kit and run: the kp, kv it prints, 4
significant digits). kf and kd are each command's where it has them (the scenarios': kf as
set, kd = 0; the example's: 0, its configuration is zero); stability and safety have no force
row, so there the paper's kf = 1, kd = 0 (as tune's report's defaults)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from hybridgen import load
from hybridgen.analysis import contact, safety, stability, tune
from hybridgen.arm import armfile
from hybridgen.kit import build

ROOT = Path(__file__).resolve().parents[2]
# |the tuned gains' worst here - the report's|: the same library code, sample and gains (JSON
# keeps a double exactly), so it is 0; more means the sample was not rebuilt as tune drew it.
SAME = 1e-12


def library(name: str, tmp: Path):
    folder = tmp / name
    shutil.copytree(ROOT / "generated" / name, folder)
    build.compile_library(folder, name)
    return load(folder)


def example_gains(name: str, tmp: Path) -> tuple[float, float]:
    """The example's kp, kv (the same on every joint), as its first line prints them."""
    out = tmp / "example"
    make = ["make", "-s", "-C", str(ROOT / "examples" / "control_loop")]
    subprocess.run([*make, f"ARM_DIR={ROOT / 'generated' / name}", f"BUILD={out}"], check=True)
    first = subprocess.run([str(out / "control_loop")], capture_output=True, text=True).stdout.splitlines()[0]
    found = re.search(r"kp = (\S+), kv = (\S+) on every joint", first)
    if found is None:
        sys.exit(f"defaults.py: the example's first line gives no gains: {first}")
    return float(found[1]), float(found[2])


def gain_sets(arm, lib, tmp: Path) -> list[tuple[str, tune.Gains]]:
    nq, nt = arm.nq, arm.nt
    paper_force = np.ones(nt), np.zeros(nt)  # kf = 1, kd = 0
    sets = [
        (
            f"`stability`'s: kp = {stability.KP:g}, kv = {stability.KV:g}",
            tune.Gains(np.full(nq, stability.KP), np.full(nq, stability.KV), *paper_force),
        )
    ]
    scenarios: dict[tuple, list[str]] = {}
    for scenario, (name, make) in contact.SCENARIOS.items():
        if name == arm.name:
            s = make(lib, None, contact.WALL_STIFFNESS, 1.0)[0]
            key = (tuple(s.kp), tuple(s.kv), tuple(s.kf))
            scenarios.setdefault(key, []).append(scenario)
    for (kp, kv, kf), names in scenarios.items():
        label = ", ".join(names)
        sets.append(
            (
                f"`contact` {label}: kp = {_list(kp)}, kv = {_list(kv)}",
                tune.Gains(*map(np.array, (kp, kv, kf)), np.zeros(nt)),
            )
        )
    if arm.name in safety.SCENARIOS:
        kp, kv = safety.gains(lib, safety.SCENARIOS[arm.name])
        w = safety.SCENARIOS[arm.name].bandwidth
        sets.append((f"`safety`'s: kp = {w:g}² M_ii, kv = 2 · {w:g} M_ii", tune.Gains(kp, kv, *paper_force)))
    kp, kv = example_gains(arm.name, tmp)
    sets.append(
        (
            f"the example's: kp = {kp:g}, kv = {kv:g}",
            tune.Gains(np.full(nq, kp), np.full(nq, kv), np.zeros(nt), np.zeros(nt)),
        )
    )
    return sets


def _list(values) -> str:
    values = [f"{v:g}" for v in values]
    return values[0] if len(set(values)) == 1 else "(" + ", ".join(values) + ")"


def where(arm, worst: dict) -> str:
    q = ", ".join(f"{np.rad2deg(v):.0f}" for v in worst["q"])
    k = "free space" if not worst["k"] else f"{worst['k']:.3g} N/m"
    return f"q = ({q})°, {tune.selection_label(arm, worst['selection'])}, {k}"


def main(out: Path) -> None:
    summary = json.loads((out / "tune.json").read_text())
    arm = armfile.load(ROOT / "arms" / f"{summary['arm']}.yaml")
    if arm.sha256 != summary["arm_sha256"] or summary["configurations_file"] is not None:
        sys.exit("defaults.py: a tune run of a bundled arm as committed, on a sample (not --configurations)")
    box = {int(q[1:]) - 1: tuple(v) for q, v in (summary["box"] or {}).items()} or None
    with tempfile.TemporaryDirectory() as tmp:
        lib = library(arm.name, Path(tmp))
        search = tune.Problem(
            arm,
            lib,
            summary["formulation"],
            summary["period"],
            summary["delay"],
            tune.parse_selections(summary["selections"], arm),
            np.zeros((summary["search"]["configurations"], arm.nq)),
            tuple(summary["stiffness"]),
            tuple(summary["rotational_stiffness"]),
        )
        qs = tune.evidence_sample(
            arm, summary["evidence"]["configurations"], summary["seed"], box, summary["at"]
        )
        evidence = tune.evidence_problem(search, qs)
        g = summary["gains"]
        tau_f = (summary.get("force_filter") or {}).get("tau_f", 0.0)  # a --force-filter run's
        tuned = tune.Gains(*(np.array(g[k]) for k in ("kp", "kv", "kf", "kd")), tau_f)
        rows = [("tuned (this run)", tuned)] + gain_sets(arm, lib, Path(tmp))
        print(f"{arm.name}: {len(qs)} configurations, {'; '.join(summary['selections'])}, ", end="")
        print(f"free space and {len(evidence.grid())} stiffnesses in {summary['stiffness']} N/m, refined")
        print("\n| gains | worst radius | where | median per configuration |\n|---|---|---|---|")
        for name, gains in rows:
            worst = tune.evaluate(evidence, gains, per_configuration=True)
            if (
                name.startswith("tuned")
                and abs(worst["radius"] - summary["evidence"]["worst"]["radius"]) > SAME
            ):
                sys.exit("defaults.py: the tuned gains' worst differs from the report's: not the same sample")
            median = float(np.median(worst["per_configuration"]))
            print(f"| {name} | {worst['radius']:.6f} | {where(arm, worst)} | {median:.6f} |")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__.split("\n\n")[1].strip())
    main(Path(sys.argv[1]))
