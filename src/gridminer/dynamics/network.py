"""Network backend: the ACTIVSg2000 case in ANDES (optional extra ``dynamics``).

Status: **incomplete** -- see :func:`simulate_network`.
"""

from __future__ import annotations

__all__ = ["simulate_network", "andes_available", "ANDES_MISSING"]

ANDES_MISSING = ("the network backend needs ANDES: pip install 'gridminer[dynamics]' "
                 "(andes==1.10.*); ANDES generates code under ~/.andes on first use (~15 s)")


def andes_available() -> bool:
    """Whether ``import andes`` works."""
    try:
        import andes  # noqa: F401
    except ImportError:
        return False
    return True


def simulate_network(scenario, **kwargs):
    """Run ``scenario`` on the ANDES network model.

    Raises
    ------
    RuntimeError
        Always, for now: ANDES missing, or the closed-loop network run not implemented yet.
    """
    if not andes_available():
        raise RuntimeError(ANDES_MISSING)
    raise RuntimeError("the ANDES network backend is not finished: the record filter, the 4-s AGC "
                       "hook and centre-of-inertia frequency are missing; use --backend sfr")
