"""Type stubs of lwrctl.controller (firmware/: Karami et al. 2019, docs/controller.md)."""
import enum
from typing import Any, Dict, List, Optional, Union

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
ArrayLike = Union[FloatArray, Any]

class StatusError(ValueError):
    """A call refused by the C++ checks."""
    status: str        # C++ Status enumerator, e.g. "kGainOutOfRange"
    description: str   # status_name() of firmware/status.hpp
    call: str          # "configure", "start", "set_targets", "set_null_space_target"
    fields: List[str]  # configuration fields that cause it, e.g. ["tasks[0].gains.kp"]

class ObserverDiscretization(enum.Enum):
    kEuler = 0
    kTrapezoid = 1

class ObserverTorqueTiming(enum.Enum):
    kHeld = 0
    kAlgorithm1 = 1

class ContactForce(enum.Enum):
    kOff = 0
    kForceTaskAxes = 1
    kFullVector = 2

class CollisionReaction(enum.Enum):
    kContinue = 0
    kReflex = 1
    kStop = 2

class TaskGains:
    kp: FloatArray  # (3,) eq. 24/25 [1/s^2]
    kd: FloatArray  # (3,) [1/s]
    kf_p: float     # eq. 23
    kf_i: float
    kf_d: float
    force_integral_limit: float

class TaskTarget:
    x_d: FloatArray    # (3,) [m]
    xd_d: FloatArray
    xdd_d: FloatArray
    R_d: FloatArray    # (3, 3)
    f_d: float         # [N]

class TaskConfig:
    gains: TaskGains
    target: TaskTarget

class NullSpaceConfig:  # eq. 26
    q_d: FloatArray
    stiffness: FloatArray
    damping: FloatArray

class ObserverConfig:  # eq. 21
    gain: FloatArray
    discretization: ObserverDiscretization
    torque_timing: ObserverTorqueTiming
    compensation: bool

class BasisConfig:  # eq. 8
    ott_columns: List[int]
    svd_rcond: float

class DlsConfig:  # Remark 4
    threshold: float
    max_damping: float

class FallbackConfig:  # section 5.4
    enabled: bool
    tau_ext_limit: FloatArray
    exit_fraction: float
    hold_time: float
    blend_in_time: float
    blend_out_time: float
    stiffness: FloatArray
    damping: FloatArray

class SafetyConfig:
    torque_scale: float
    joint_limit_margin: float
    q_invalid_margin: float
    qd_invalid_factor: float
    f_max: float
    dt_max: float
    brake_time: float
    stale_hold_cycles: int
    stale_fault_cycles: int

class SensorModel:
    """The stated sensor model of the plausibility check of q and qd (firmware/sensing.hpp)."""
    def __init__(self) -> None: ...
    plausibility: bool
    encoder_counts_per_rev: float
    q_noise: float
    qd_noise: float
    gate_sigmas: float
    unmodelled_torque: FloatArray
    prediction_delay_cycles: int
    bias_time: float
    max_replaced_cycles: int
    tare_force_at_start: bool
    force_bias_limit: float

class LoopDesign:
    """Gain shaping of the joint-space loops (config.hpp); shaping = False is eq. 26 as printed."""
    def __init__(self) -> None: ...
    shaping: bool
    damping_bound: float
    stiffness_bound: float
    @staticmethod
    def for_margin_and_delay(inertia_margin: float, delay_cycles: int) -> LoopDesign: ...

class CollisionConfig:
    enabled: bool
    lower: FloatArray
    upper: FloatArray
    impact: FloatArray
    speed_margin: FloatArray
    inertia_error: float
    startup_blanking: float
    release_fraction: float
    isolation_level: FloatArray
    isolation_fraction: float
    detection_gain: float
    impact_corner: float
    reaction: CollisionReaction
    reflex_gain: FloatArray
    reflex_time: float
    stop_deceleration: float
    hold_stiffness: FloatArray
    hold_damping: FloatArray
    isolation_tie_fraction: float
    isolation_tie_level: float
    isolation_stations_per_cycle: int
    friction_coefficient: float
    isolation_tool_sensor: bool
    tool_sensor_fraction: float
    isolation_prefer_seen_joint: bool
    isolation_junction_distance: float

class CollisionReport:
    contact_class: str
    impact: bool
    reacting: bool
    link: int
    ambiguous_link: int
    fitted: bool
    fit_age: float
    fit_residual: float
    time_since_detection: float
    force: FloatArray
    point: FloatArray
    torque: FloatArray
    residual: FloatArray
    impact_residual: FloatArray
    lower_level: FloatArray
    upper_level: FloatArray
    impact_level: FloatArray

class _Config:
    tasks: List[TaskConfig]
    null_space: NullSpaceConfig
    observer: ObserverConfig
    basis: BasisConfig
    dls: DlsConfig
    fallback: FallbackConfig
    safety: SafetyConfig
    collision: CollisionConfig
    sensing: SensorModel
    loop: LoopDesign
    contact_force: ContactForce
    nominal_dt: float
    def __init__(self) -> None: ...  # default_config<Stack>()
    def copy(self) -> "_Config": ...

class _Output:
    tau: FloatArray               # eq. 19, saturated
    tau_command: FloatArray
    residual: FloatArray          # r_k, eq. 21
    tau_ext_estimate: FloatArray
    task_error: FloatArray        # (num_tasks, 3)
    task_velocity: FloatArray
    force_error: float
    force_integral: float
    null_space_error: FloatArray  # eq. 26
    singularity_measure: List[float]
    basis: List[str]
    fallback_blend: float
    null_space_gain_scale: float
    joint_gain_scale: FloatArray
    collision: CollisionReport
    mode: str                     # Mode, e.g. "kTasks"
    status_bits: int
    status_flags: List[str]       # Flag names, e.g. ["kTorqueSaturated"]
    saturated_joints: int
    limit_joints: int
    velocity_joints: int
    stale_joints: int
    q_glitch_joints: int
    qd_glitch_joints: int

class _Controller:
    Config: type
    Output: type
    tasks: List[Dict[str, Any]]
    num_tasks: int
    main_levels: int
    def __init__(self, params_file: Optional[str] = ...) -> None: ...
    @staticmethod
    def default_config() -> Any: ...
    def configure(self, config: Any) -> None: ...
    def start(self, q0: ArrayLike, qd0: Optional[ArrayLike] = ..., f0: Optional[ArrayLike] = ...) -> None: ...
    def step(self, q: ArrayLike, qd: ArrayLike, f_tip: Optional[ArrayLike] = ..., dt: float = ...,
             joints_fresh: int = ..., force_fresh: bool = ...) -> Any: ...
    def set_targets(self, targets: List[TaskTarget]) -> None: ...
    def set_null_space_target(self, q_d: ArrayLike) -> None: ...
    def clear_fault(self) -> None: ...
    def clear_collision(self) -> None: ...
    @property
    def fault_latched(self) -> bool: ...
    @property
    def started(self) -> bool: ...
    @property
    def config(self) -> Any: ...

class CaseI(_Controller): ...
class CaseII(_Controller): ...
class CaseIII(_Controller): ...

limits: Dict[str, float]
