r"""Named worlds: ``nominal`` (today's simulation), ``realistic`` (a lab arm on a real table), and
the paper's case in its honest worlds, ``paper-realistic`` (a groove) and ``paper-wall`` (a wall
that only pushes), and the tasks that hold the tool's orientation, ``pad-realistic`` and
``probe-realistic``.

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
  seed 0 (and the arm's name: no two arms share a sequence); inertias, centres of mass, lengths
  as in the URDF;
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

``pad-realistic`` (what ``run panda-polish --world realistic`` runs): ``realistic``'s sensors,
encoders, control timing, mass draws, torque limits and 2 mm offset, with the pad held flat in a
compliant **groove** of the same k and c that rocks it as a disc of radius a = 25 mm on a
Winkler layer (k a²/4 = 15.6 N·m/rad, c a²/4), without surface friction: a contact that can let
go would have to let the pad tip onto its edge, which is not simulated, and the plant that rocks
the pad has no friction. ``probe-realistic`` (``ur5-probe``): the same with a = 5 mm (0.63
N·m/rad), a probe's flat seat.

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

__all__ = [
    "CONTACT_STIFFNESS",
    "CONTROL_PRESETS",
    "DESCRIPTIONS",
    "EFFECTIVE_MASS",
    "PAD_RADIUS",
    "PRESETS",
    "PROBE_RADIUS",
    "SCENARIO_WORLDS",
    "SENSOR_PRESETS",
    "TOOL_PRESETS",
]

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


def _pad(radius: float) -> dict[str, Any]:
    """``realistic`` with the tool's orientation held by its contact: a pad (or a probe's seat)
    of radius a held flat in a compliant groove of realistic's k and c, rocking with k a²/4 and
    c a²/4, without friction (:class:`~hybridctl.plant.CompliantPlant`)."""
    contact = {**_REALISTIC["contact"], "model": "groove", "friction": 0.0, "pad_radius": radius}
    return {**_REALISTIC, "contact": contact}


PAD_RADIUS = 0.025
"""a [m] of ``pad-realistic``: a polishing pad of 50 mm across (an assumption)."""

PROBE_RADIUS = 0.005
"""a [m] of ``probe-realistic``: a probe's flat seat of 10 mm across (an assumption)."""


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
        "pad-realistic": _frozen(_pad(PAD_RADIUS)),
        "probe-realistic": _frozen(_pad(PROBE_RADIUS)),
    }
)
"""Every preset's world table, by name (read-only)."""


def _force_sensor(
    rate: float, latency: int, noise: float, bias: float, drift: float, resolution: float
) -> dict[str, Any]:
    """A ``[world.sensors.force]`` table with every key set (a preset replaces the section)."""
    return {
        "rate": rate,
        "latency": latency,
        "noise": noise,
        "bias": bias,
        "drift": drift,
        "resolution": resolution,
        "filter": 0.0,
    }


SENSOR_PRESETS: MappingProxyType[str, MappingProxyType[str, Any]] = MappingProxyType(
    {
        # ATI Gamma SI-32-2.5 / Mini45 class, streamed over Net F/T at up to 7 kHz and read at
        # the 1 kHz control loop: resolution 6.25 mN (roboticscenter.ai F/T selection guide);
        # noise σ = one resolution step, latency 1 sample (1 ms, UDP + the loop), drift
        # 2 mN/√s: assumptions; bias 0 (zeroed in free space).
        "ati-gamma": _frozen(_force_sensor(1000.0, 1, 0.00625, 0.0, 0.002, 0.00625)),
        # Robotiq FT 300-S: 100 Hz, 0.1 N noise (the guide above); a 30 s static hold shows
        # σ = 0.6 N (forum.universal-robots.com/t/internal-force-sensor-properties/229), taken
        # as a random walk 0.6 N/√30 s ≈ 0.11 N/√s; resolution 0.1 N, latency 1 sample
        # (10 ms) and bias 0 after zeroing: assumptions.
        "robotiq-ft300": _frozen(_force_sensor(100.0, 1, 0.1, 0.0, 0.11, 0.1)),
        # UR e-Series built-in FT sensor, 500 Hz over RTDE (UniversalRobots client library
        # #85); accuracy ±2.5 N (infoneva.com, low confidence), taken as a 2.5 N bias and
        # 0.5 N noise; the CB-series internal estimate's 3.6 N σ (UR forum thread above) is
        # the older sensorless one. Latency 1 sample (2 ms), drift 0.05 N/√s, resolution 0.1 N:
        # assumptions.
        "ur-e-series": _frozen(_force_sensor(500.0, 1, 0.5, 2.5, 0.05, 0.1)),
        # Franka's estimated external wrench O_F_ext_hat_K, 1 kHz: offsets of 1.4, −0.37 and
        # 1.72 N at rest, steady (frankarobotics/franka_ros#404), taken as a 1.5 N bias and no
        # drift; noise 0.15 N (the EE force RMSE of Kružić et al.'s estimator, in simulation);
        # latency 1 sample. The bias is pose-dependent on the robot; here it is the constant
        # of the start (an assumption), and the estimate is exact otherwise.
        "franka-estimate": _frozen(_force_sensor(1000.0, 1, 0.15, 1.5, 0.0, 0.0)),
    }
)
"""Force sensors by name, as ``[world.sensors] force = "<name>"`` (or ``--world W+<name>``)
names them: every key of ``[world.sensors.force]``, with the sources in the comments above."""

CONTROL_PRESETS: MappingProxyType[str, MappingProxyType[str, Any]] = MappingProxyType(
    {
        # Franka FCI: 1 kHz torque interface, the command applies one period later.
        "franka-fci": _frozen({"rate": 1000.0, "delay": 1}),
        # UR RTDE: 500 Hz on the e-Series (125 Hz on CB3; UniversalRobots client library #85),
        # one period (2 ms) of delay (the "2 ms cycle" of the low-confidence infoneva page;
        # 4–10 ms are reported in practice). Torque control over it is an assumption.
        "ur-rtde": _frozen({"rate": 500.0, "delay": 1}),
    }
)
"""Control interfaces by name, as ``[world] control = "<name>"`` (or ``--world W+<name>``) names
them: the keys of ``[world.control]``."""

TOOL_PRESETS: MappingProxyType[str, MappingProxyType[str, Any]] = MappingProxyType(
    {
        # An example tool, not a product: a 1 kg polishing spindle or gripper with its centre of
        # mass 10 cm out along the flange's z (an assumption; the payloads of the UR5e and the
        # Panda are 5 and 3 kg). The force sensor reads it between the flange and the surface.
        "tool-1kg": _frozen({"mass": 1.0, "com": (0.0, 0.0, 0.1), "compensation": "gravity"}),
        "tool-1kg-uncompensated": _frozen(
            {"mass": 1.0, "com": (0.0, 0.0, 0.1), "compensation": "none"}
        ),
    }
)
"""Tools on a wrist force sensor by name, as ``[world] tool = "<name>"`` (or ``--world
W+<name>``) names them: the keys of ``[world.tool]``."""

DESCRIPTIONS: MappingProxyType[str, str] = MappingProxyType(
    {
        "nominal": "the controller's own model: rigid bilateral contact, ideal sensors, no delay",
        "realistic": "a lab arm on a table 2 mm off: masses ±10 %, 1 kHz control, 1-sample "
        "force latency, 0.05 N noise, compliant one-sided contact 1e5 N/m, μ = 0.2",
        "paper-realistic": "realistic for the paper's case: its wall a compliant groove (pushes "
        "and pulls), not offset",
        "paper-wall": "paper-realistic with a wall that only pushes (for paper-push)",
        "pad-realistic": "realistic for a pad held flat (panda-polish): a frictionless "
        "compliant groove that rocks a pad of radius 25 mm with k a²/4",
        "probe-realistic": "pad-realistic with a probe's seat of radius 5 mm (ur5-probe)",
        "ati-gamma": "force sensor: ATI Gamma class, 1 kHz, 6.25 mN resolution and noise",
        "robotiq-ft300": "force sensor: Robotiq FT 300, 100 Hz, 0.1 N noise, 0.11 N/√s drift",
        "ur-e-series": "force sensor: UR e-Series built-in, 500 Hz, 0.5 N noise, 2.5 N bias",
        "franka-estimate": "force estimate: Franka O_F_ext_hat_K, 1 kHz, 0.15 N noise, 1.5 N bias",
        "franka-fci": "control: Franka FCI, 1 kHz torque, one period of delay",
        "ur-rtde": "control: UR RTDE, 500 Hz, one period of delay",
        "tool-1kg": "tool: 1 kg, 10 cm out, on a wrist sensor; zeroed and its weight taken out",
        "tool-1kg-uncompensated": "tool: the same 1 kg tool, its weight left in the reading",
    }
)
"""One line per preset (worlds, force sensors, control interfaces, tools), as ``hybridctl worlds``
lists them."""

SCENARIO_WORLDS: MappingProxyType[str, MappingProxyType[str, str]] = MappingProxyType(
    {
        "paper": MappingProxyType({"realistic": "paper-realistic"}),
        "paper-push": MappingProxyType({"realistic": "paper-wall"}),
        "panda-polish": MappingProxyType({"realistic": "pad-realistic"}),
        "ur5-probe": MappingProxyType({"realistic": "probe-realistic"}),
    }
)
"""The preset a world name means for a scenario, where it differs: ``realistic`` for the paper's
case is ``paper-realistic`` (a table 2 mm off cannot hold its arm through the fold); for the
tasks that hold the tool's orientation, a groove that rocks the pad (a contact that can let go
would have to let the pad tip onto its edge, which is not simulated)."""
