"""Type stubs of lwrctl.model (the C++ model of model/, docs/model.md)."""
import enum
from typing import Any, Dict, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
ArrayLike = Union[FloatArray, Any]

class Frame(enum.IntEnum):
    """Standard-DH link frames 1..7 and the tool tip (index into fk())."""
    LINK1 = 0
    LINK2 = 1
    LINK3 = 2
    LINK4 = 3
    LINK5 = 4
    LINK6 = 5
    LINK7 = 6
    TOOL = 7

FLANGE: Frame  # LINK7, DH frame 7
WRIST: Frame   # LINK5, origin of DH frame 5 ("end of link 5" in the paper)
NUM_JOINTS: int
NUM_FRAMES: int

def read_params_file(path: str = ...) -> Dict[str, Any]: ...
def default_params_path() -> str: ...

class Model:
    """The generated LWR4 model. q, qd, qdd: (7,) or (N, 7) float64; outputs get a leading N.

    Eq. 1 of the paper: M(q) qdd + C(q, qd) qd + g(q) = tau - tau_ext - J_f^T f_f, dM/dt = C + C^T.
    """
    def __init__(self, params_file: Optional[str] = ...) -> None: ...
    @property
    def source(self) -> str: ...
    @property
    def q_min(self) -> FloatArray: ...
    @property
    def q_max(self) -> FloatArray: ...
    @property
    def qd_max(self) -> FloatArray: ...
    @property
    def tau_max(self) -> FloatArray: ...
    @property
    def tool_tip_in_flange(self) -> FloatArray: ...
    @property
    def gravity_vector(self) -> FloatArray: ...
    def fk(self, q: ArrayLike) -> FloatArray:
        """(8, 4, 4) or (N, 8, 4, 4): base-frame transforms of link frames 1..7 and the tool tip."""
    def point_position(self, q: ArrayLike, frame: Union[Frame, int], offset: Optional[ArrayLike] = ...) -> FloatArray:
        """(3,) or (N, 3)."""
    def jacobian(self, q: ArrayLike, frame: Union[Frame, int], offset: Optional[ArrayLike] = ...) -> FloatArray:
        """(6, 7) or (N, 6, 7): geometric point Jacobian, rows 0-2 linear, 3-5 angular (eq. 2)."""
    def jacobian_dot(self, q: ArrayLike, qd: ArrayLike, frame: Union[Frame, int],
                     offset: Optional[ArrayLike] = ...) -> FloatArray:
        """(6, 7) or (N, 6, 7): dJ/dt along qd."""
    def jacobian_dot_qd(self, q: ArrayLike, qd: ArrayLike, frame: Union[Frame, int],
                        offset: Optional[ArrayLike] = ...) -> FloatArray:
        """(6,) or (N, 6): the bias acceleration Jdot qd (eq. 4 at qdd = 0)."""
    def dynamics(self, q: ArrayLike, qd: ArrayLike) -> Tuple[FloatArray, FloatArray, FloatArray]:
        """(M, C, g) of eq. 1: (7, 7), (7, 7), (7,) or with a leading N."""
    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> FloatArray:
        """RNEA: tau = M qdd + C qd + g, (7,) or (N, 7)."""
