r"""Named worlds: ``nominal`` (today's simulation), ``realistic`` (a lab arm on a real table), and
the paper's case in its honest worlds, ``paper-realistic`` (a groove) and ``paper-wall`` (a wall
that only pushes).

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

``paper-realistic`` (what ``hybridctl paper --world realistic`` runs): ``realistic``'s sensors,
encoders, control timing, mass draws and torque limits, with the paper's wall as a **groove**
(``model = "groove"``): compliant on both sides with the same k and c, since the paper's
λ_d = 10 sin t pushes half of the time and pulls the other half, and μ = 0.2. The wall is *not*
offset: the paper's arm crosses the fold q = (0, π), where both branches of Φ = 0 meet at the
base; a wall moved by ε turns that crossing into an avoided one (the level set u w + w²/2 = ε
near it, u = q1, w = q2 − π), so that following the paper's branch through it would make the
tip pass 2ε from the base while link 1 turns by π — no arm can do it, and every law leaves the
branch there. ``paper-wall``: the same with a wall that only pushes (``model = "compliant"``),
for the one-sided variant ``paper-push``.

Sources of the numbers (docs/worlds.md gives the links):
1 kHz torque control with the torque held is Franka FCI's interface; σ_F = 0.05 N at 1 kHz is
an ATI-class strain-gauge sensor's noise (the FT 300's is 0.1 N at 100 Hz); k = 1e5 N/m is a
wooden or plastic table top (10⁴–10⁵ N/m, 50 N/mm in the approach-impact example of
hung-pham.com), μ = 0.2 the low end of the 0.2–0.5 range of wiping data (an assumption); the
±10 % mass draw and the encoder resolution (a 17-bit encoder, as on the UR and Franka joints)
are assumptions of the same order as the identification errors reported for these arms.
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Any

__all__ = ["CONTACT_STIFFNESS", "DESCRIPTIONS", "EFFECTIVE_MASS", "PRESETS", "SCENARIO_WORLDS"]

CONTACT_STIFFNESS = 1e5
"""k of the realistic contact [N/m]."""

EFFECTIVE_MASS = 2.5
"""m_eff [kg] for which the realistic contact is critically damped, c = 2 √(k m_eff)."""


def _frozen(table: dict[str, Any]) -> MappingProxyType[str, Any]:
    return MappingProxyType({k: _frozen(v) if isinstance(v, dict) else v for k, v in table.items()})


_REALISTIC: dict[str, Any] = {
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


def _paper(model: str) -> dict[str, Any]:
    """``realistic`` with the paper's wall unmoved and of the given contact model."""
    table = {**_REALISTIC, "surface": {"offset": 0.0}}
    table["contact"] = {**_REALISTIC["contact"], "model": model}
    return table


PRESETS: MappingProxyType[str, MappingProxyType[str, Any]] = MappingProxyType(
    {
        "nominal": _frozen({}),
        "realistic": _frozen(_REALISTIC),
        "paper-realistic": _frozen(_paper("groove")),
        "paper-wall": _frozen(_paper("compliant")),
    }
)
"""Every preset's world table, by name (read-only)."""

DESCRIPTIONS: MappingProxyType[str, str] = MappingProxyType(
    {
        "nominal": "the controller's own model: rigid bilateral contact, ideal sensors, no delay",
        "realistic": "a lab arm on a table 2 mm off: masses ±10 %, 1 kHz control, 1-sample "
        "force latency, 0.05 N noise, compliant one-sided contact 1e5 N/m, μ = 0.2",
        "paper-realistic": "realistic for the paper's case: its wall a compliant groove (pushes "
        "and pulls), not offset",
        "paper-wall": "paper-realistic with a wall that only pushes (for paper-push)",
    }
)
"""One line per preset, as ``hybridctl worlds`` lists them."""

SCENARIO_WORLDS: MappingProxyType[str, MappingProxyType[str, str]] = MappingProxyType(
    {
        "paper": MappingProxyType({"realistic": "paper-realistic"}),
        "paper-push": MappingProxyType({"realistic": "paper-wall"}),
    }
)
"""The preset a world name means for a scenario, where it differs: ``realistic`` for the paper's
case is ``paper-realistic`` (a table 2 mm off cannot hold its arm through the fold)."""
