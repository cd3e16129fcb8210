"""lwrctl.can: a bus log of a canopen run decoded by the hal, and hand-made frames."""
import numpy as np
import pytest

from lwrctl import can, sim


@pytest.fixture(scope="module")
def bus_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("canopen")
    r = sim.run("case3", duration=0.05, transport="canopen", out_dir=d)
    assert r.summary["result"]["status"] == "ok"
    return d / "bus.log"


def test_canopen_run_log(bus_log):
    recs = can.read_candump(str(bus_log))
    kinds = {r["kind"] for r in recs}
    assert {"NMT", "SYNC", "SDO request", "SDO response", "RPDO", "TPDO"} <= kinds
    assert not [r for r in recs if "error" in r]
    states = can.cia402_states(recs)
    assert set(range(1, 8)) <= set(states)
    for node in range(1, 8):
        assert states[node][-1][1] == "operation enabled", states[node]
    syncs = [r for r in recs if r["kind"] == "SYNC"]
    assert len(syncs) >= 40
    torques = [r["values"] for r in recs if r["kind"] == "RPDO" and r["node"] == 4]
    assert any("0x2071.0 N m" in v for v in torques)


def test_hand_made_frames(tmp_path):
    log = tmp_path / "x.log"
    log.write_text("\n".join([
        "(1.000000) can0 000#8201",              # NMT reset communication, node 1
        "(1.000100) can0 601#4041600000000000",  # SDO upload request 0x6041
        "(1.000200) can0 581#8041600000000206",  # abort 0x06020000
        "(1.000300) can0 081#1042080000000000",  # EMCY 0x4210, error register 0x08
        "(1.000400) can0 701#7F",                # heartbeat pre-operational
    ]) + "\n")
    recs = can.read_candump(str(log))
    assert recs[0]["kind"] == "NMT" and recs[0]["command"] == "reset communication" and recs[0]["node"] == 1
    assert recs[1]["command"] == "upload" and recs[1]["object"] == "0x6041.0"
    assert recs[2]["command"] == "abort" and recs[2]["abort_code"] == 0x06020000
    assert "not exist" in recs[2]["abort_name"].lower()
    assert recs[3]["kind"] == "EMCY" and recs[3]["code"] == 0x4210 and recs[3]["class"] == "temperature"
    assert recs[4]["kind"] == "heartbeat" and recs[4]["state"]
    assert recs[0]["time"] == 1.0


def test_bad_lines_raise(tmp_path):
    log = tmp_path / "bad.log"
    log.write_text("(1.0) can0 zz#00\n")
    with pytest.raises(ValueError, match="bad.log:1"):
        can.read_candump(str(log))
    with pytest.raises(ValueError):
        can.read_candump(str(tmp_path / "missing.log"))
    with pytest.raises(ValueError):
        can.read_candump(str(log), torque_object="other")
