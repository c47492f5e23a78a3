r"""Independent coordinates and the tangent basis L of a constraint, continuous through rank loss.

Coordinate partitioning (McClamroch–Wang, and the paper's eq. 5): the velocity indices are split
into independent ones a (nv − m of them) and dependent ones b (m), so that on the manifold
Φ(q) = 0

.. math::

    J_a v_a + J_b v_b = 0 \;\Rightarrow\; v = L v_a, \qquad
    L = P \begin{bmatrix} I \\ -J_b^{-1} J_a \end{bmatrix},

with P the permutation back to joint order. The independent rows of L are the identity, so the
reduced coordinates are the independent joints themselves, and for the paper's arm on its wall
L = [1, −2]ᵀ exactly.

Rank loss. Where J_b is singular (σ_min(J_b) below ``rank_tolerance``) the formula is 0/0: at the
paper's start q = (0, π) floating point turns it into [1, −1], a wrong tangent. There the basis is
*held*: the last regular basis computed on this constraint is returned (the motion is continuous,
so the branch it was on continues), flagged ``rank_deficient`` with a logged warning on entry.
With no history, a user ``branch_hint`` (tangent directions at the bifurcation) selects the
branch; with neither, :class:`~constraints.exceptions.BranchAmbiguous` is raised, because two
branches cross there and nothing says which one is meant.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from constraints.exceptions import BranchAmbiguous, InvalidConstraint, TooManyConstraints
from constraints.kernels import (
    TANGENT_AMBIGUOUS,
    TANGENT_ENTERED_RANK_LOSS,
    TANGENT_LEFT_RANK_LOSS,
    TangentLayout,
    TangentMemory,
    particular_solution,
    tangent_basis,
)

__all__ = ["NullSpaceInfo", "TangentBasis"]

logger = logging.getLogger(__name__)


class NullSpaceInfo(NamedTuple):
    """The tangent basis at one configuration and how it was obtained."""

    L: np.ndarray
    """Tangent basis (nv, nv − m), J_Φ L = 0, identity on the independent rows."""
    sigma_min: float
    """Smallest singular value of J_b, the measure of rank loss [units of J_Φ]."""
    rank_deficient: bool
    """True where σ_min < rank_tolerance: L is then the held basis or the hint."""
    source: str
    """``"partition"`` (computed here), ``"held"`` (last regular basis) or ``"hint"``."""


class TangentBasis:
    """Partition into independent/dependent coordinates and the branch-continuous basis L.

    Args:
        nv: number of velocity coordinates.
        m: number of constraints.
        independent: velocity indices of the independent coordinates (nv − m of them); chosen
            automatically at the first regular configuration when None.
        branch_hint: tangent direction(s) (nv,) or (nv, nv − m) selecting the branch at a
            configuration of rank loss that has no history.
        rank_tolerance: σ_min(J_b) below which the Jacobian counts as rank deficient.
    """

    def __init__(
        self,
        nv: int,
        m: int,
        independent: Sequence[int] | None = None,
        branch_hint: np.ndarray | None = None,
        rank_tolerance: float = 1e-6,
    ) -> None:
        if m > nv:
            raise TooManyConstraints(
                f"{m} constraints on an arm with {nv} degrees of freedom: at most {nv} "
                "(and at most nv - 1 leave any motion)"
            )
        if not (np.isfinite(rank_tolerance) and rank_tolerance > 0):
            raise ValueError(f"rank_tolerance must be a positive number; got {rank_tolerance}")
        self.nv, self.m, self.k = nv, m, nv - m
        self.rank_tolerance = float(rank_tolerance)
        self._independent: np.ndarray | None = None
        self._dependent: np.ndarray | None = None
        if independent is not None:
            self._set_partition(np.asarray(independent, dtype=int))
        self._hint = None if branch_hint is None else self._check_hint(branch_hint)
        self._layout: TangentLayout | None = None
        self._memo: tuple[np.ndarray, NullSpaceInfo] | None = None
        self.reset()

    # -------------------------------------------------------------------------------- partition
    def _set_partition(self, independent: np.ndarray) -> None:
        if (
            independent.shape != (self.k,)
            or len(set(independent.tolist())) != self.k
            or independent.min(initial=0) < 0
            or independent.max(initial=0) >= self.nv
        ):
            raise TooManyConstraints(
                f"the independent coordinates must be {self.k} distinct indices in [0, {self.nv}); "
                f"got {independent.tolist()} (nv = {self.nv}, m = {self.m})"
            )
        self._layout = None
        self._independent = np.sort(independent)
        self._dependent = np.setdiff1d(np.arange(self.nv), self._independent)
        self._template = np.zeros((self.nv, self.k))
        self._template[self._independent] = np.eye(self.k)

    @property
    def branch_hint(self) -> np.ndarray | None:
        """The tangent direction(s) given as ``branch_hint`` (checked, (nv, nv − m)), or None."""
        return self._hint

    @property
    def is_partitioned(self) -> bool:
        """Whether the independent coordinates are chosen (given, or found at a regular q)."""
        return self._independent is not None

    @property
    def independent(self) -> np.ndarray:
        """Velocity indices of the independent coordinates (k,)."""
        if self._independent is None:
            raise BranchAmbiguous(
                "the independent coordinates are not chosen yet: evaluate the constraint once at "
                "a regular configuration or name them (independent_joints=...)"
            )
        return self._independent

    @property
    def dependent(self) -> np.ndarray:
        """Velocity indices of the dependent coordinates (m,)."""
        self.independent  # noqa: B018 - raises if the partition is not chosen yet
        return self._dependent  # type: ignore[return-value]

    def choose_partition(self, J: np.ndarray) -> None:
        """Pick the best-conditioned dependent set: the first m pivots of a pivoted QR of J."""
        import scipy.linalg  # only needed once per constraint: keeps imports light

        _, _, pivots = scipy.linalg.qr(J, mode="economic", pivoting=True)
        dependent = np.sort(pivots[: self.m])
        self._set_partition(np.setdiff1d(np.arange(self.nv), dependent))
        logger.debug("independent coordinates chosen: %s", self._independent)

    def ensure_partition(self, J: np.ndarray) -> None:
        """Choose the partition from J if none is chosen yet."""
        if self._independent is None:
            self.choose_partition(J)

    def _check_hint(self, hint: np.ndarray) -> np.ndarray:
        wanted = f"branch_hint must be {self.k} finite tangent direction(s) of length {self.nv}"
        try:
            array = np.asarray(hint, dtype=float)
        except (TypeError, ValueError):
            raise InvalidConstraint(f"{wanted}; got {hint!r}") from None
        if array.size != self.nv * self.k:
            raise InvalidConstraint(f"{wanted}; got shape {array.shape}")
        array = array.reshape(self.nv, self.k)
        if not np.isfinite(array).all():
            raise InvalidConstraint(f"{wanted}; got non-finite entries")
        return array

    # ------------------------------------------------------------------------------------ basis
    def prepare(self, J: np.ndarray) -> None:
        """Choose the partition if none is chosen yet: from the branch hint where J vanishes
        (a configuration of rank loss with no history), otherwise from J (pivoted QR)."""
        if self._independent is not None:
            return
        if np.linalg.norm(J) < self.rank_tolerance and self._hint is not None:
            import scipy.linalg  # only needed once per constraint: keeps imports light

            _, _, pivots = scipy.linalg.qr(self._hint.T, mode="economic", pivoting=True)
            self._set_partition(np.sort(pivots[: self.k]))
        else:
            self.choose_partition(J)

    def layout(self) -> TangentLayout:
        """The partition and the hinted basis as a record for compiled code (see
        :func:`constraints.kernels.tangent_basis`); the branch history is :attr:`memory`."""
        if self._layout is None:
            hint = np.zeros((self.nv, self.k))
            if self._hint is not None:
                block = self._hint[self.independent]
                if abs(np.linalg.det(block)) < 1e-12:
                    raise BranchAmbiguous(
                        "branch_hint does not move the independent coordinates "
                        f"{self.independent.tolist()}: give a hint with an invertible "
                        "independent block"
                    )
                hint = self._hint @ np.linalg.inv(block)
            self._layout = TangentLayout(
                self.independent.astype(np.int64),
                self.dependent.astype(np.int64),
                self._template,
                self.rank_tolerance,
                hint,
                self._hint is not None,
            )
        return self._layout

    @property
    def memory(self) -> TangentMemory:
        """The branch history (last regular basis, rank-loss flag), updated by every
        evaluation; :meth:`reset` starts it afresh."""
        return self._memory

    def basis(self, J: np.ndarray) -> NullSpaceInfo:
        """The tangent basis at a configuration with constraint Jacobian J (m, nv).

        The result for the last J object is memoised: callers that share one evaluation of
        the constraint (the plant and a controller at the same state) compute it once.
        """
        memo = self._memo
        if memo is not None and memo[0] is J:
            return memo[1]
        self.prepare(J)
        L, sigma, rank_deficient, event = tangent_basis(self.layout(), self._memory, J)
        if event:
            self.report(event, sigma)
        if rank_deficient:
            source = "held" if self._memory.flags[0] else "hint"
        else:
            source = "partition"
        info = NullSpaceInfo(L, sigma, rank_deficient, source)
        self._memo = (J, info)
        return info

    def report(self, event: int, sigma: float) -> None:
        """Log a change of regime returned by :func:`~constraints.kernels.tangent_basis` (the
        first entry into rank loss of a run as a warning, the next ones as info), or raise
        :class:`BranchAmbiguous` when the branch cannot be determined."""
        if event == TANGENT_ENTERED_RANK_LOSS:
            self._entries += 1
            logger.log(
                logging.WARNING if self._entries == 1 else logging.INFO,
                "constraint Jacobian rank loss: σ_min(J_b) = %.2e < %.1e; holding the %s tangent "
                "basis until it is regular again",
                sigma,
                self.rank_tolerance,
                "last regular" if self._memory.flags[0] else "hinted",
            )
        elif event == TANGENT_LEFT_RANK_LOSS:
            logger.info("constraint Jacobian regular again (σ_min(J_b) = %.2e)", sigma)
        elif event == TANGENT_AMBIGUOUS:
            raise BranchAmbiguous(
                f"the constraint Jacobian has lost rank here (σ_min(J_b) = {sigma:.2e} < "
                f"{self.rank_tolerance:.1e}) and this constraint has no history: two branches "
                "of Φ(q) = 0 may cross here. Give branch_hint=<tangent direction(s)> (for the "
                "paper's arm on its wall, [1, -2]) or start from a regular configuration."
            )

    def use_memory(self, memory: TangentMemory) -> TangentMemory:
        """Continue from another branch history (a second reader of the same constraint at
        other states, e.g. a controller behind encoders); returns the one it replaces."""
        previous = self.memory
        self._memory, self._memo = memory, None
        return previous

    def reset(self) -> None:
        """Forget the branch history (the partition is kept): every run starts from here."""
        self._memory = TangentMemory(np.zeros((self.nv, self.k)), np.zeros(2, dtype=np.int64))
        self._memo = None
        self._entries = 0  # entries into rank loss since: the first one is warned of

    def particular_solution(
        self, J: np.ndarray, rhs: np.ndarray, rank_deficient: bool
    ) -> np.ndarray:
        """The vector p (nv,) with p_a = 0 and J p = rhs: p_b = J_b⁻¹ rhs (zero at rank loss,
        where the held basis has zero time derivative)."""
        return particular_solution(J, rhs, self.dependent.astype(np.int64), rank_deficient)
