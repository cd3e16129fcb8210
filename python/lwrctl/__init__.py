"""lwrctl: Python bindings of the lwrctl controller firmware (issue 21, docs/python.md).

A thin layer over the C++ core: values are copied in and out as numpy float64 arrays of
fixed shape; every computation is the C++ one.

- lwrctl.model       the LWR4 model (FK, point Jacobians, Jdot qd, M, C, g, inverse dynamics)
- lwrctl.controller  the controller-observer stacks CaseI, CaseII, CaseIII of Karami et al. 2019
- lwrctl.sim         scenarios on the Bullet plant, the demo table, the collision study
- lwrctl.can         candump logs decoded by the hal (NMT, SYNC, SDO, PDO, EMCY, CiA 402)
"""
from . import can, controller, model, sim
from ._version import __version__

__all__ = ["model", "controller", "sim", "can", "__version__"]
