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


def test_pdo_mapping_from_the_logged_sdo_writes(bus_log, tmp_path):
    """The canopen run configures its PDOs by SDO: every PDO is decoded by that mapping, and
    the same frames without the configuration part (default JointDrives mapping) agree."""
    recs = can.read_candump(str(bus_log))
    pdos = [r for r in recs if r["kind"] in ("RPDO", "TPDO")]
    assert pdos and all(r["mapping"] == "log" for r in pdos)
    lines = [l for l in bus_log.read_text().splitlines() if not (" 58" in l[:30] or " 60" in l[:30])]
    trimmed = tmp_path / "pdo_only.log"
    trimmed.write_text("\n".join(lines) + "\n")
    again = [r for r in can.read_candump(str(trimmed)) if r["kind"] in ("RPDO", "TPDO")]
    assert len(again) == len(pdos) and all(r["mapping"] == "default" for r in again)
    assert [r["values"] for r in again] == [r["values"] for r in pdos]


def test_custom_mapping_and_sdo_through_the_hal_client(tmp_path):
    log = tmp_path / "custom.log"
    log.write_text("\n".join([
        "(2.000000) can0 609#2F001A0000000000", "(2.000100) can0 589#60001A0000000000",  # 0x1A00.0 = 0
        "(2.000200) can0 609#23001A0110004160", "(2.000300) can0 589#60001A0100000000",  # .1 = 0x60410010
        "(2.000400) can0 609#23001A0208006160", "(2.000500) can0 589#60001A0200000000",  # .2 = 0x60610008
        "(2.000600) can0 609#2F001A0002000000", "(2.000700) can0 589#60001A0000000000",  # .0 = 2
        "(2.001000) can0 189#27060A",                                                    # TPDO1 of node 9
        "(2.002000) can0 609#4000200100000000", "(2.002100) can0 589#8000200100000206",  # upload, abort
        "(2.003000) can0 609#2200200100000000",                                          # not the hal's
    ]) + "\n")
    recs = can.read_candump(str(log), drives=[], sensor=0)
    pdo = recs[8]
    assert pdo["kind"] == "TPDO" and pdo["mapping"] == "log" and pdo["node"] == 9
    assert pdo["values"] == {"0x6041.0": 0x0627, "0x6061.0": 10}
    assert pdo["cia402_state"] == "operation enabled"
    assert recs[10]["command"] == "abort" and recs[10]["abort_code"] == 0x06020000
    assert "error" in recs[11]
    assert not any("error" in r for r in recs[:11])


def test_drive_fault_run_shows_emcy_and_fault_states(tmp_path):
    r = sim.run("case3", duration=0.4, transport="canopen", drive_fault_at=0.3, out_dir=tmp_path)
    assert r.summary["result"]["status"] == "bus_fault"
    recs = can.read_candump(str(tmp_path / "bus.log"))
    emcy = [x for x in recs if x["kind"] == "EMCY"]
    assert emcy and emcy[0]["node"] == 4 and emcy[0]["code"] == 0x4310 and emcy[0]["class"] == "temperature"
    states = [s for _, s in can.cia402_states(recs)[4]]
    assert states[-1] in ("fault reaction active", "fault") and "operation enabled" in states
    assert [s for _, s in can.cia402_states(recs)[3]][-1] != "fault"


def test_directory_is_no_log(tmp_path):
    with pytest.raises(ValueError, match="is a directory"):
        can.read_candump(str(tmp_path))
