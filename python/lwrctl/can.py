"""lwrctl.can: candump logs decoded by the hal (hal/, docs/hal.md).

read_candump() parses each line with the hal's parse_candump and decodes it with the hal's
decoders; cia402_states() turns the drives' statuswords into a state time line per node.
"""
from __future__ import annotations

from typing import Any, Dict, List, Sequence, Tuple

from ._lwrctl.can import CIA402_STATES, read_candump

__all__ = ["read_candump", "cia402_states", "CIA402_STATES"]


def cia402_states(records: Sequence[Dict[str, Any]]) -> Dict[int, List[Tuple[float, str]]]:
    """Per node, the (time, CiA 402 state) of every statusword whose state differs from the previous."""
    out: Dict[int, List[Tuple[float, str]]] = {}
    for r in records:
        state = r.get("cia402_state")
        if state is None:
            continue
        line = out.setdefault(r["node"], [])
        if not line or line[-1][1] != state:
            line.append((r["time"], state))
    return out
