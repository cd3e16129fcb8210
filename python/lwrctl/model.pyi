"""Type stubs of lwrctl.model (the C++ model of model/, docs/model.md)."""
from typing import Any, ClassVar, Dict, Optional, SupportsIndex, Tuple, Union

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
ArrayLike = Union[FloatArray, Any]

class Frame:
    """Standard-DH link frames 1..7 and the tool tip (index into fk()).

    A pybind11 enum, not an enum.IntEnum: a Frame is no int and does not compare equal to
    one (Frame.TOOL == 7 is False); int(f), f.value and operator.index(f) give the index
    (fk(q)[Frame.TOOL] works), Frame(7) is Frame.TOOL. Wherever a frame is taken, an int
    or numpy integer 0..7 is accepted too (a bool is not).
    """
    LINK1: ClassVar[Frame]  # 0
    LINK2: ClassVar[Frame]  # 1
    LINK3: ClassVar[Frame]  # 2
    LINK4: ClassVar[Frame]  # 3
    LINK5: ClassVar[Frame]  # 4
    LINK6: ClassVar[Frame]  # 5
    LINK7: ClassVar[Frame]  # 6
    TOOL: ClassVar[Frame]   # 7
    __members__: ClassVar[Dict[str, Frame]]
    def __init__(self, value: SupportsIndex) -> None: ...
    def __int__(self) -> int: ...
    def __index__(self) -> int: ...
    def __eq__(self, other: object) -> bool: ...
    def __hash__(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def value(self) -> int: ...

FrameLike = Union[Frame, SupportsIndex]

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
    def point_position(self, q: ArrayLike, frame: FrameLike, offset: Optional[ArrayLike] = ...) -> FloatArray:
        """(3,) or (N, 3)."""
    def jacobian(self, q: ArrayLike, frame: FrameLike, offset: Optional[ArrayLike] = ...) -> FloatArray:
        """(6, 7) or (N, 6, 7): geometric point Jacobian, rows 0-2 linear, 3-5 angular (eq. 2)."""
    def jacobian_dot(self, q: ArrayLike, qd: ArrayLike, frame: FrameLike,
                     offset: Optional[ArrayLike] = ...) -> FloatArray:
        """(6, 7) or (N, 6, 7): dJ/dt along qd."""
    def jacobian_dot_qd(self, q: ArrayLike, qd: ArrayLike, frame: FrameLike,
                        offset: Optional[ArrayLike] = ...) -> FloatArray:
        """(6,) or (N, 6): the bias acceleration Jdot qd (eq. 4 at qdd = 0)."""
    def dynamics(self, q: ArrayLike, qd: ArrayLike) -> Tuple[FloatArray, FloatArray, FloatArray]:
        """(M, C, g) of eq. 1: (7, 7), (7, 7), (7,) or with a leading N."""
    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> FloatArray:
        """RNEA: tau = M qdd + C qd + g, (7,) or (N, 7)."""
