r"""``custom-surface``: a user :class:`~constraints.surfaces.ImplicitSurface` defined in Python.

The UR5's tool point runs a circle on a wavy sheet φ(x) = z − z0 − a sin(k (x − x0)) = 0
(a = 1 cm, wavelength 2π/k ≈ 21 cm), whose gradient is given and whose Hessian comes from
finite differences. The rest of the scenario is the data description of ``ur5-plane``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from constraints import ImplicitSurface
from hybridctl.scenarios.base import Scenario
from hybridctl.scenarios.spec import build_scenario, load_spec

__all__ = ["custom_surface_scenario", "wavy_sheet"]

SHEET_HEIGHT = 0.389
"""z0 [m], the sheet's mean height (the ``ur5-plane`` table)."""
AMPLITUDE = 0.01
"""a [m]."""
WAVENUMBER = 30.0
"""k [1/m]."""
ORIGIN_X = 0.35
"""x0 [m]."""


def wavy_sheet(
    height: float = SHEET_HEIGHT,
    amplitude: float = AMPLITUDE,
    wavenumber: float = WAVENUMBER,
    origin_x: float = ORIGIN_X,
) -> ImplicitSurface:
    """φ(x) = z − height − amplitude · sin(wavenumber (x − origin_x)), with its gradient."""

    def phi(x: np.ndarray) -> float:
        return float(x[2] - height - amplitude * np.sin(wavenumber * (x[0] - origin_x)))

    def gradient(x: np.ndarray) -> np.ndarray:
        slope = -amplitude * wavenumber * np.cos(wavenumber * (x[0] - origin_x))
        return np.array([slope, 0.0, 1.0])

    bounds = ((origin_x - 0.15, -0.05, height - 0.05), (origin_x + 0.15, 0.27, height + 0.05))
    return ImplicitSurface(phi, gradient, name="wavy sheet", bounds=bounds)


def custom_surface_scenario(**overrides: Any) -> Scenario:
    """The ``ur5-plane`` description with its table replaced by :func:`wavy_sheet`."""
    from hybridctl.scenarios import SCENARIO_FILES

    spec = load_spec(SCENARIO_FILES["ur5-plane"])
    spec["name"] = "custom-surface"
    spec["description"] = (
        "UR5: the tool point runs a circle (r = 8 cm) on a wavy sheet z = z0 + a sin(k(x − x0)), "
        "a user ImplicitSurface, at 10 N"
    )
    spec["constraint"]["surfaces"] = [wavy_sheet()]
    spec["reference"]["normal"] = [0.0, 0.0, 1.0]
    spec["claims"] = {"t_from": 1.0, "position_mm": 2.0, "force_N": 1.0, "phi_m": 1e-6}
    return build_scenario(spec, **overrides)
