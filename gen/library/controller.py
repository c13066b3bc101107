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

import numpy as np

from .loader import Library

# The configuration's fields that are arrays, with their size: "nq" or "nt".
_ARRAYS = {
    "S": ("nt", "nt"),
    "kp": ("nq",),
    "kv": ("nq",),
    "kf": ("nt",),
    "kd": ("nt",),
    "ki": ("nt",),
    "z_max": ("nt",),
    "dtau_max": ("nq",),
}


class Controller:
    """One controller: ``P_controller_init`` with the configuration given (every remedy off by
    default), then ``step`` once per ``period``. Errors raise hybridgen.HybridgenError with
    the C status (ERR_BAD_CONFIG, ERR_BAD_SELECTION, ...)."""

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
        if "controller" not in lib.structs:
            raise ValueError(f"{lib.name}: its manifest has no controller; run codegen again")
        self.lib = lib
        self.settings = {
            "S": S,
            "kp": kp,
            "kv": kv,
            "kf": kf,
            "kd": kd,
            "ki": ki,
            "z_max": z_max,
            "dtau_max": dtau_max,
            "period": period,
            "tau_f": tau_f,
            "formulation": formulation,
            "saturate": saturate,
        }
        self.state = lib.structs["controller"]()
        lib.controller_init(self.state, self._config(self.settings))
        self._zeros = np.zeros(lib.nt, dtype=lib.dtype)

    def _config(self, settings: dict) -> ctypes.Structure:
        lib = self.lib
        config = lib.structs["controller_config"]()
        sizes = {"nq": lib.nq, "nt": lib.nt}
        for name, shape in _ARRAYS.items():
            value = settings[name]
            shape = tuple(sizes[d] for d in shape)
            array = np.zeros(shape) if value is None else np.asarray(value, dtype=float)
            if array.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
            np.ctypeslib.as_array(getattr(config, name))[:] = array.ravel()
        config.period = float(settings["period"])
        config.tau_f = float(settings["tau_f"])
        config.formulation = lib._formulation(settings["formulation"])
        config.saturate = int(bool(settings["saturate"]))
        return config

    def configure(self, **changes) -> None:
        """A run-time change (``P_controller_configure``): the settings given replace the current
        ones, the state carries over (the header's "Run-time changes")."""
        unknown = set(changes) - set(self.settings)
        if unknown:
            raise TypeError(f"unknown settings {sorted(unknown)}; known: {sorted(self.settings)}")
        settings = {**self.settings, **changes}
        self.lib.controller_configure(self.state, self._config(settings))
        self.settings = settings

    def step(self, q, qd, T_des, f, f_des, xd_des=None) -> np.ndarray:
        """One tick: tau (NQ) from the samples q, qd, f, the targets T_des, f_des and the desired
        task velocity xd_des (NT, world frame; None: zeros, a set-point)."""
        return self.lib.controller_step(
            self.state, q, qd, T_des, self._zeros if xd_des is None else xd_des, f, f_des
        )

    def reset(self) -> None:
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
        return bool(self.state.seeded)
