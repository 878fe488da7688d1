"""Layer 2 -- the vectorised mission solver (imports only :mod:`spart_uq.model`)."""
from .mission import OUTPUTS
from .simulate import ENGINES, INPUTS, SPIN_LAWS, simulate

__all__ = ["simulate", "OUTPUTS", "INPUTS", "SPIN_LAWS", "ENGINES"]
