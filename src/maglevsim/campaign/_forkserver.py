"""What the forkserver of a campaign's local workers imports (:data:`~maglevsim.campaign.local.PRELOAD`).

Made once in the forkserver and inherited by every worker it forks: the worker's modules
(:mod:`~maglevsim.campaign.worker`), the module of the linear stepper's compiled kernels (numba)
and the unit registry (pint), which every worker's first scenario would otherwise build again.
"""

from __future__ import annotations

from ..simulation import _kernels  # noqa: F401
from ..units import _registry
from . import worker  # noqa: F401

__all__: list[str] = []

_registry()
