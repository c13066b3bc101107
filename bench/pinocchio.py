"""Pinocchio's C++ API from the ``pin`` wheel, and the bench's DH arms as Pinocchio models."""

from __future__ import annotations

import platform
import shutil
import sys
import sysconfig
from pathlib import Path

import numpy as np

from hybridgen.arm import armfile
from hybridgen.evidence import reference
from hybridgen.symbolic.printer import literal

from . import BenchError

EIGEN_INCLUDE = Path("/usr/include/eigen3")


# Compile definitions of Pinocchio's CMake target pinocchio::pinocchio_default.
PINOCCHIO_DEFINES = [
    "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
    "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
    "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
]


def pinocchio_prefix() -> Path:
    """Where the ``pin`` wheel put Pinocchio's headers and libpinocchio_default.so: in this
    environment's site-packages, or in one it adds to its path (a venv layered on another)."""
    for site in (sysconfig.get_paths()["purelib"], *sys.path):
        prefix = Path(site) / "cmeel.prefix"
        if (prefix / "include" / "pinocchio").is_dir() and list(
            (prefix / "lib").glob("libpinocchio_default.so*")
        ):
            return prefix
    raise BenchError(
        f"Pinocchio's C++ API not found under {sysconfig.get_paths()['purelib']}/cmeel.prefix: "
        "pip install '.[bench]' (make bench does)"
    )


def preflight() -> Path:
    """Check every tool the harness needs, before the first arm; returns Pinocchio's prefix."""
    missing = [tool for tool in ("gcc", "g++") if shutil.which(tool) is None]
    if not (EIGEN_INCLUDE / "Eigen" / "Dense").is_file():
        missing.append("libeigen3-dev")
    if not any(
        Path(d).glob("liblapack.so") for d in ("/usr/lib", f"/usr/lib/{platform.machine()}-linux-gnu")
    ):
        missing.append("liblapack-dev")
    if missing:
        raise BenchError(
            f"make bench needs {', '.join(missing)}: sudo apt-get install g++ liblapack-dev libeigen3-dev"
        )
    return pinocchio_prefix()


def _row_major(matrix) -> list[str]:
    return [literal(float(v)) for v in np.asarray(matrix).ravel()]


def pinocchio_chain(arm: armfile.Arm) -> dict:
    """The DH chain as a Pinocchio model, joint by joint (rendered into the harness).

    Standard DH, Rz(theta + q) Tz(d) Tx(a) Rx(alpha) = [Rz(theta) Tz(d)] Rz(q) [Tx(a) Rx(alpha)]
    (Rz and Tz commute): the joint placement is the previous link's rest [Tx(a) Rx(alpha)]
    (the base for the first) times Rz(theta) Tz(d), the body sits at the link's rest. Modified
    DH, Rx(alpha) Tx(a) Rz(theta + q) Tz(d): the whole fixed part is the joint placement, the
    body sits at the joint. Prismatic joints likewise, with Tz(q) for Rz(q).
    """
    rest = reference.fixed_transform(arm.base)
    joints = []
    for j in arm.joints:
        a, alpha, d, theta = j.dh  # the bench's arms are DH tables
        if arm.convention == "standard":
            fixed = reference.dh_transform("standard", 0.0, 0.0, d, theta)
            body = reference.dh_transform("standard", a, alpha, 0.0, 0.0)
        else:
            fixed, body = reference.dh_transform("modified", a, alpha, d, theta), np.eye(4)
        joints.append(
            {
                "type": "RZ" if j.revolute else "PZ",
                "placement": _row_major(rest @ fixed),
                "body": _row_major(body),
                "mass": literal(j.mass),
                "com": [literal(c) for c in j.com],
                "inertia": _row_major(j.inertia_matrix()),
            }
        )
        rest = body
    return {
        "joints": joints,
        "tool": _row_major(rest @ reference.fixed_transform(arm.tool)),
        "gravity": [literal(g) for g in arm.gravity],
    }
