r"""Named worlds: ``nominal`` (today's simulation) and ``realistic`` (a lab arm on a real table).

A preset is a world table, as a scenario's ``[world]`` would hold it; ``preset = "realistic"``
in such a table starts from it, and the table's other keys override it
(:meth:`~hybridctl.world.World.from_table`).

``nominal``: the plant is the controller's own model — the nominal URDF and surfaces, the
scenario's [plant] friction, rigid bilateral contact, ideal sensors (exact encoders, the force of
the same instant), control every simulation step without delay, no torque limit, no lag.

``realistic``:

- control at 1 kHz (torque held between control instants), no computation delay;
- force sensor sampled at 1 kHz with 1 sample of latency and 0.05 N of white noise (standard
  deviation), no bias, no filter; encoders of 2¹⁷ = 131072 counts per turn (4.8e-5 rad), the
  velocity differentiated from them and filtered with τ_v = 2 ms;
- link masses scaled by factors drawn uniformly in [0.9, 1.1] (±10 %), one per link, with
  seed 0; inertias, centres of mass, lengths as in the URDF;
- each surface 2 mm from its nominal place, along its normal ∇φ;
- compliant contact that can only push (unilateral), k = 1e5 N/m, critically damped for an
  effective mass of :data:`EFFECTIVE_MASS` = 2.5 kg at the tool along the normal:
  c = 2 √(k m_eff) = 1000 N·s/m (the arms' own effective masses 1/(n̂ᵀ J M⁻¹ Jᵀ n̂) at their
  scenarios' starts are 1.8 kg for the Z1 and the paper's arm and 3.4 kg for the UR5 and the
  Panda, damping ratios 1.2 and 0.86); Coulomb friction μ = 0.2 on the surface;
- torque limits from the URDF's joint efforts; no actuator lag.
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Any

__all__ = ["CONTACT_STIFFNESS", "EFFECTIVE_MASS", "PRESETS"]

CONTACT_STIFFNESS = 1e5
"""k of the realistic contact [N/m]."""

EFFECTIVE_MASS = 2.5
"""m_eff [kg] for which the realistic contact is critically damped, c = 2 √(k m_eff)."""


def _frozen(table: dict[str, Any]) -> MappingProxyType[str, Any]:
    return MappingProxyType({k: _frozen(v) if isinstance(v, dict) else v for k, v in table.items()})


PRESETS: MappingProxyType[str, MappingProxyType[str, Any]] = MappingProxyType(
    {
        "nominal": _frozen({}),
        "realistic": _frozen(
            {
                "seed": 0,
                "arm": {"mass_scale": {"dist": "uniform", "low": 0.9, "high": 1.1}},
                "surface": {"offset": 0.002},
                "contact": {
                    "model": "compliant",
                    "stiffness": CONTACT_STIFFNESS,
                    "damping": 2.0 * math.sqrt(CONTACT_STIFFNESS * EFFECTIVE_MASS),
                    "law": "spring-damper",
                    "friction": 0.2,
                },
                "actuators": {"torque_limit": "urdf", "lag": 0.0},
                "sensors": {
                    "encoder": {"resolution": 2**17, "noise": 0.0, "velocity_filter": 0.002},
                    "force": {"rate": 1000.0, "latency": 1, "noise": 0.05},
                },
                "control": {"rate": 1000.0, "delay": 0},
            }
        ),
    }
)
"""Every preset's world table, by name (read-only)."""
