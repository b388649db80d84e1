"""Test support, installed with pinbal for its tests, its benchmarks and the examples.

- ``chain_urdf``: URDFs of planar chains that obey pinbal's body conventions (numpy only);
- ``crocoddyl_reference``: pinbal's balance problem rebuilt in Crocoddyl (needs crocoddyl);
- ``transcription``: the direct-transcription oracle, CasADi + IPOPT (needs casadi).

crocoddyl and casadi are the test extra (``pip install "pinbal[test]"``): this package imports
none of its modules, and each module imports its own only when imported itself.
"""
from __future__ import annotations

import importlib
from types import ModuleType


def require(name: str) -> ModuleType:
    """The test extra's module ``name``, or an ImportError that says how to install it."""
    try:
        return importlib.import_module(name)
    except ImportError as error:
        raise ImportError(f"{name} is part of pinbal's test extra: pip install 'pinbal[test]'") from error
