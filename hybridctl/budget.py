"""What a request would cost, estimated before anything is allocated: a run's steps, a
reference's samples, a study's trials. A request over the limit is refused with the estimate and
the key that caused it, instead of filling the memory or running for hours.

The limit is :data:`MEMORY_LIMIT` bytes, ``HYBRIDCTL_MEMORY_LIMIT`` in the environment (in GiB)
where it is set.
"""

from __future__ import annotations

import math
import os

from hybridctl.exceptions import InvalidParameterError

__all__ = ["MEMORY_LIMIT", "TooMuchWork", "check_count", "memory_limit"]

MEMORY_LIMIT = 8 * 2**30
"""The largest estimate accepted by default [bytes]: 8 GiB."""


class TooMuchWork(InvalidParameterError):
    """A request whose estimated memory exceeds the limit (:func:`memory_limit`)."""


def memory_limit() -> float:
    """The limit [bytes]: ``HYBRIDCTL_MEMORY_LIMIT`` [GiB] where it is set, else
    :data:`MEMORY_LIMIT`.

    Raises:
        InvalidParameterError: the variable is not a positive number.
    """
    given = os.environ.get("HYBRIDCTL_MEMORY_LIMIT")
    if given is None:
        return float(MEMORY_LIMIT)
    try:
        gib = float(given)
    except ValueError:
        gib = math.nan
    if not (math.isfinite(gib) and gib > 0):
        raise InvalidParameterError(
            f"HYBRIDCTL_MEMORY_LIMIT must be a positive number of GiB; got {given!r}"
        )
    return gib * 2**30


def check_count(count: float, bytes_each: float, what: str, cause: str) -> int:
    """``count`` items of ``bytes_each`` [bytes] each, as an int, once their estimate is within
    the limit.

    Args:
        count: how many (a float: t_end / dt may be huge or not finite).
        bytes_each: the memory one item needs [bytes].
        what: what is counted ("steps of the run").
        cause: the keys that set the count ("t_end = 1e+300 s over dt = 0.0005 s").

    Raises:
        TooMuchWork: the estimate exceeds the limit (the message gives both and the cause).
    """
    limit = memory_limit()
    estimate = count * bytes_each
    if not (math.isfinite(estimate) and estimate <= limit):
        count_text = f"{count:.3g}" if math.isfinite(count) else "an unbounded number of"
        raise TooMuchWork(
            f"{cause} asks for {count_text} {what}, about {estimate / 2**30:.3g} GiB, over the "
            f"limit of {limit / 2**30:g} GiB: shorten or coarsen it (or raise "
            "HYBRIDCTL_MEMORY_LIMIT [GiB])"
        )
    return int(count)
