"""The core: the algebra of the projection and the allocation, on any constraint Jacobian.

It needs no Pinocchio and no compiler: :mod:`.tolerance` (the one rank rule),
:mod:`.status` (the status vocabulary), :mod:`.validation` (argument checks),
:mod:`.projection` (P, P1, Q, the margins) and :mod:`.allocation` (eqs. (15), (16), min-max).
"""

from .allocation import Allocation
from .projection import Projection

__all__ = ["Allocation", "Projection"]
