"""``hybridgen.Controller``: the generated library's sampled controller (``P_controller_*``) from
Python, its state a ctypes copy of the C struct ``P_controller``.

    lib = hybridgen.load("generated/panda")
    ctl = hybridgen.Controller(lib, S=S, kp=kp, kv=kv, kf=kf, formulation="damped", period=1e-3)
    tau = ctl.step(q, qd, T_des, f, f_des)          # xd_des=None: a set-point
    ctl.configure(S=S_contact)                       # a contact transition, between two steps
    ctl.reset()

The law, the order of its steps and what happens after an error are the header's ("The
controller"); every remedy is off unless given. Standard library and numpy only.
"""

from __future__ import annotations

import ctypes
import inspect
from dataclasses import asdict

import numpy as np

from ..kit import contract
from .loader import Library, _array, _scalar, _wrap, formulation_doc

# The settings, in the order of Controller's parameters: the shape of each array ("nq" or "nt"
# for the arm's joints and task rows; () a number) and what it is, its units and range. The
# same as the C struct's fields (lib.manifest["structs"], the header's P_controller_config);
# tests/test_python_api.py checks that every field is here.
_SETTINGS = {
    "S": (("nt", "nt"), "selection matrix, symmetric idempotent (1 = position-controlled task row)"),
    "kp": (("nq",), "position gain per joint (N m/rad or N/m), >= 0"),
    "kv": (("nq",), "velocity gain per joint (N m s/rad or N s/m), >= 0"),
    "kf": (("nt",), "force gain per task row (dimensionless), >= 0"),
    "formulation": ((), ""),
    "period": ((), "control period T (s), > 0"),
    "kd": (("nt",), "force-direction damping per task row (N s/m, N m s/rad), >= 0; 0: off"),
    "ki": (("nt",), "force-error integral gain per task row (1/s), >= 0; 0: off"),
    "z_max": (
        ("nt",),
        "anti-windup clamp of the integral per task row (N, N m), >= 0, > 0 where ki > 0",
    ),
    "tau_f": ((), "force filter time constant (s), >= 0; 0: off"),
    "dtau_max": (("nq",), "torque-rate limit per joint (N m/s, N/s), >= 0; 0: off for that joint"),
    "saturate": ((), "True: clamp the output to the joints' effort limits, as lib.saturate does"),
}


class Controller:
    def __init__(
        self,
        lib: Library,
        S,
        kp,
        kv,
        kf=None,
        formulation: str | int = "min_norm",
        period: float = 1e-3,
        kd=None,
        ki=None,
        z_max=None,
        tau_f: float = 0.0,
        dtau_max=None,
        saturate: bool = False,
    ):
        if not isinstance(lib, Library):
            raise TypeError(
                f"Controller(): lib must be what hybridgen.load(folder) returns, got {_name(lib)}"
            )
        if "controller" not in lib.structs:
            raise ValueError(f"Controller(): {lib.name}: its manifest has no controller; run codegen again")
        self.lib = lib
        self.settings = {
            "S": S,
            "kp": kp,
            "kv": kv,
            "kf": kf,
            "formulation": formulation,
            "period": period,
            "kd": kd,
            "ki": ki,
            "z_max": z_max,
            "tau_f": tau_f,
            "dtau_max": dtau_max,
            "saturate": saturate,
        }
        config = self._config(self.settings, "Controller()")
        self.state = lib.structs["controller"]()
        lib.controller_init(self.state, config)
        self._zeros = np.zeros(lib.nt, dtype=lib.dtype)

    def __repr__(self) -> str:
        """What a session shows: the arm, the formulation, the period and the selected rows."""
        settings = self.settings
        selected = np.diag(np.asarray(settings["S"], dtype=float).reshape(self.lib.nt, self.lib.nt))
        rows = " ".join(r for r, s in zip(self.lib.manifest["task"], selected) if s == 1) or "none"
        return (
            f"<hybridgen.Controller of {self.lib.name!r}: {str(settings['formulation']).lower()}, "
            f"period {settings['period']:g} s, position-controlled rows: {rows}>"
        )

    def _config(self, settings: dict, caller: str) -> ctypes.Structure:
        """The C configuration of ``settings``; a value that is not one is a one-line TypeError
        or ValueError naming ``caller`` and the setting."""
        lib = self.lib
        config = lib.structs["controller_config"]()
        sizes = {"nq": lib.nq, "nt": lib.nt, "n": 0}
        try:
            for name, (shape, _) in _SETTINGS.items():
                value = settings[name]
                if name == "formulation":
                    config.formulation = lib._formulation(value)
                elif name == "saturate":
                    config.saturate = int(bool(value))
                elif not shape:
                    setattr(config, name, _scalar(value, name))
                else:
                    shape = [sizes[d] for d in shape]
                    array = np.zeros(shape) if value is None else _array(value, name, shape, lib.dtype)
                    np.ctypeslib.as_array(getattr(config, name))[:] = array.ravel()
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"{caller}: {exc}") from None
        return config

    def configure(self, **changes) -> None:
        """A run-time change (C: controller_configure): the settings given replace the current ones,
        the others stay; the state carries over (the filter, the rate limiter and the seeding stay,
        the integral keeps its value on the rows that stay force-controlled, clamped to z_max). A
        contact transition is configure(S=...) between two steps. On an error nothing changes.

        Arguments: any of the settings of Controller(), by keyword."""
        unknown = next((k for k in changes if k not in self.settings), None)
        if unknown is not None:
            raise TypeError(
                f"configure() got an unexpected keyword argument {unknown!r}; the settings are "
                + ", ".join(self.settings)
            )
        settings = {**self.settings, **changes}
        self.lib.controller_configure(self.state, self._config(settings, "configure()"))
        self.settings = settings

    def step(self, q, qd, T_des, f, f_des, xd_des=None, xdd_des=None) -> np.ndarray:
        """One tick (C: controller_step, or controller_step_accel when xdd_des is given): the
        joint torque command from this period's samples.

        With every remedy off (kd, ki, tau_f, dtau_max 0, saturate False) and xd_des None, it is
        lib.hybrid_step(q, qd, T_des, S, f, f_des, kp, kv, kf, formulation) bit for bit; the
        remedies act in this order: force filter, position part, force part with damping and
        integral, integral update, rate limit, saturation.

        Arguments (NQ joints, NT task rows, arrays of numbers):
          q: joint positions (rad or m); (NQ,)
          qd: joint velocities (rad/s or m/s); (NQ,)
          T_des: desired world -> tool homogeneous transform (position in m); (4, 4)
          f: measured wrench the tool exerts, task rows, world frame (N, N m); (NT,)
          f_des: desired wrench the tool exerts, task rows, world frame (N, N m); (NT,)
          xd_des: desired task velocity, task rows, world frame (m/s, rad/s); (NT,); None: zeros,
            a set-point
          xdd_des: desired task acceleration, task rows, world frame (m/s^2, rad/s^2); (NT,),
            fed forward as tau += M(q) thetadd_ff, thetadd_ff = xdd_des through the
            formulation's map (position-controlled directions only), before the rate limit
            and the saturation; None: controller_step (zeros give the same bits)

        Returns:
          tau: joint torque command (N m or N); (NQ,)

        Raises:
          TypeError, ValueError: a missing or unknown argument, an array of another shape.
          hybridgen.HybridgenError: the C status of a failed tick (ERR_NONFINITE for a NaN
            sample, ...); tau is then 0 and the state unseeded: command lib.hold on that tick.
        """
        xd_des = self._zeros if xd_des is None else xd_des
        call = "controller_step" if xdd_des is None else "controller_step_accel"
        try:
            if xdd_des is None:
                return self.lib.controller_step(self.state, q, qd, T_des, xd_des, f, f_des)
            return self.lib.controller_step_accel(self.state, q, qd, T_des, xd_des, xdd_des, f, f_des)
        except (TypeError, ValueError) as exc:  # named as the user called it, the C function after
            text = str(exc).removeprefix(f"{call}(): ")
            raise type(exc)(f"Controller.step(): {text} (C: {self.lib.name}_{call})") from None

    def reset(self) -> None:
        """Unseeds the state (C: controller_reset): z = 0, and the next step seeds the filter and
        the rate limiter. The configuration stays."""
        self.lib.controller_reset(self.state)

    def _field(self, name: str) -> np.ndarray:
        return np.ctypeslib.as_array(getattr(self.state, name)).copy()

    @property
    def z(self) -> np.ndarray:
        """The force-error integral (N, N m), task rows."""
        return self._field("z")

    @property
    def fh(self) -> np.ndarray:
        """The filtered force of the last tick (N, N m), task rows."""
        return self._field("fh")

    @property
    def tau_prev(self) -> np.ndarray:
        """The last output (what the rate limiter compares with)."""
        return self._field("tau_prev")

    @property
    def seeded(self) -> bool:
        """False until the first good tick after init, reset or an error."""
        return bool(self.state.seeded)


def _name(value) -> str:
    return type(value).__name__


def _doc() -> str:
    """Controller's docstring: what it is, every setting (shape, units, range, whether one number
    will do), the formulations from the contract, what it raises."""
    lines = [
        "One sampled controller of a generated library (C: controller_init, then controller_step",
        "once per period): hybrid_step's law with its state (force filter, force-error integral,",
        "rate limiter) in a ctypes copy of the C struct, and the departures from the paper, each off",
        "unless given. Change settings between two steps with configure(), unseed with reset().",
        "",
        "    ctl = hybridgen.Controller(lib, S=S, kp=400, kv=40, formulation='damped')",
        "    tau = ctl.step(q, qd, T_des, f, f_des)",
        "",
        "Arguments (NQ = lib.nq joints, NT = lib.nt task rows):",
        "  lib: the library, hybridgen.load(folder)",
    ]
    defaults = inspect.signature(Controller).parameters
    shapes = {(): "a number", ("nq",): "(NQ,)", ("nt",): "(NT,)", ("nt", "nt"): "(NT, NT)"}
    for name, (shape, text) in _SETTINGS.items():
        if name == "formulation":
            lines.append(formulation_doc([asdict(f) for f in contract.FORMULATIONS]))
            lines.append(f"    default {defaults[name].default!r}")
            continue
        kind = "True or False" if name == "saturate" else shapes[shape]
        if name in contract.BROADCAST:
            kind += " or one number for all"
        default = defaults[name].default
        if default is None:
            kind += "; default None: zeros"
        elif default is not inspect.Parameter.empty:
            kind += f"; default {default!r}"
        lines.append(_wrap(f"{name}: {text}; {kind}", "  "))
    lines += [
        "",
        "Raises:",
        "  TypeError: an unknown setting, or a value that is not numbers.",
        "  ValueError: an array of another shape, an unknown formulation name.",
        "  hybridgen.HybridgenError: the C controller_init refused the configuration:",
    ]
    refused = ("ERR_NONFINITE", "ERR_BAD_FORMULATION", "ERR_BAD_SELECTION", "ERR_BAD_CONFIG")
    lines += [_wrap(f"{n} ({v}): {m}", "    ") for n, v, m in contract.ERROR_CODES if n in refused]
    return "\n".join(lines)


Controller.__doc__ = _doc()


class _Unchanged:
    """configure's default: the setting stays as it is."""

    def __repr__(self) -> str:
        return "unchanged"


# configure's parameters: every setting, by keyword only; one not given stays as it is.
Controller.configure.__signature__ = inspect.Signature(
    [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    + [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=_Unchanged()) for name in _SETTINGS]
)
