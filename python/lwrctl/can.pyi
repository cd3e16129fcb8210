"""Type stubs of lwrctl.can (hal/ decoders, docs/hal.md)."""
from typing import Any, Dict, List, Sequence, Tuple

CIA402_STATES: List[str]

def read_candump(path: str, drives: Sequence[int] = ..., sensor: int = ...,
                 torque_object: str = ...) -> List[Dict[str, Any]]: ...
def cia402_states(records: Sequence[Dict[str, Any]]) -> Dict[int, List[Tuple[float, str]]]: ...
