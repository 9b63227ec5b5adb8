"""Named numerical tolerances.

All floating-point comparisons in zonoset go through one frozen
:class:`Tolerances` object. Functions that compare floats accept ``tol=`` (a
``Tolerances`` instance); the module-level :data:`DEFAULT` is used otherwise.
There is no global setter: pass a custom instance where you need one::

    >>> from zonoset.tolerances import Tolerances, DEFAULT
    >>> loose = DEFAULT.replace(containment=1e-6)
    >>> loose.containment
    1e-06
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

__all__ = ["Tolerances", "DEFAULT"]


@dataclass(frozen=True, slots=True)
class Tolerances:
    """Tolerances used by set operations.

    Attributes
    ----------
    feasibility : float
        Primal feasibility tolerance handed to LP/QP solvers, and the slack
        allowed when a solver's point is checked against its constraints.
    containment : float
        Absolute slack of containment tests: a point ``x`` is in
        ``{H x <= h}`` when ``H x - h <= containment + rtol * scale``.
    rtol : float
        Relative part of comparisons; ``scale`` is the magnitude of the
        compared quantities (e.g. ``max(1, |h|)``).
    zero_generator : float
        Generators whose 2-norm is below ``zero_generator * max(1, max norm)``
        are dropped by exact compaction.
    parallel : float
        Two generators are merged when ``1 - |cos angle| <= parallel``.
    rank : float
        Relative singular-value threshold for rank decisions (affine hull,
        invertibility): singular values below ``rank * s_max`` count as zero.
    """

    feasibility: float = 1e-8
    containment: float = 1e-7
    rtol: float = 1e-9
    zero_generator: float = 1e-12
    parallel: float = 1e-12
    rank: float = 1e-10

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not (v >= 0.0) or v == float("inf"):
                raise ValueError(f"Tolerances.{f.name} must be a finite float >= 0, got {v!r}")

    def replace(self, **changes: float) -> "Tolerances":
        """Return a copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def slack(self, scale: float | object = 1.0) -> float | object:
        """Allowed absolute slack ``containment + rtol * scale`` for quantities of size ``scale``."""
        return self.containment + self.rtol * scale


DEFAULT = Tolerances()
