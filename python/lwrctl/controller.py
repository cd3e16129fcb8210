"""lwrctl.controller: the controller-observer of Karami et al. 2019 (firmware/, docs/controller.md).

CaseI, CaseII, CaseIII are the paper's three task stacks (section 5). Each has a Config
(Config<Stack> of firmware/config.hpp with the C++ field names), configure(), start(),
step() returning an Output (torque of eq. 19, residual of eq. 21, task errors, status
flags and mode by their C++ names, the collision report) and the set-point changes.
A call the C++ checks refuse raises StatusError (a ValueError) with .status (the C++
Status name), .description and .fields (the configuration fields that cause it).
Vector fields are numpy copies: assign a whole array (cfg.null_space.q_d = q), an
element assignment on the returned copy does not reach the configuration.
"""
from ._lwrctl.controller import (CaseI, CaseII, CaseIII, BasisConfig, CollisionConfig, CollisionReaction,
                                 CollisionReport, ContactForce, DlsConfig, FallbackConfig, NullSpaceConfig,
                                 LoopDesign, ObserverConfig, ObserverDiscretization, ObserverTorqueTiming,
                                 SafetyConfig, SensorModel, StatusError, TaskConfig, TaskGains, TaskTarget,
                                 limits)

__all__ = ["CaseI", "CaseII", "CaseIII", "BasisConfig", "CollisionConfig", "CollisionReaction",
           "CollisionReport", "ContactForce", "DlsConfig", "FallbackConfig", "LoopDesign",
           "NullSpaceConfig", "ObserverConfig", "ObserverDiscretization", "ObserverTorqueTiming", "SafetyConfig",
           "SensorModel", "StatusError", "TaskConfig", "TaskGains", "TaskTarget", "limits"]
