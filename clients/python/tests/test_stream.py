"""Stream against a real tensorcald on a simulated rig, and the line parser."""

import math
import re
import subprocess
import time

import pytest

import tensorcal
from tensorcal import stream


def test_every_class_parses_to_its_type_and_keeps_unknown_members():
    v = tensorcal.parse_line('{"class":"VERSION","release":"tensorcal 0.6","proto":1}')
    assert isinstance(v, stream.Version) and v.proto == 1 and v.extra == {}
    t = tensorcal.parse_line(
        '{"class":"TENSOR","time":"2026-12-13T00:00:00.050Z","t":0.05,"seq":7,'
        '"b":[1,2,3],"tmi":3.7,"G":[[1,0,0],[0,-1,0],[0,0,0]],"Bxx":1,"Bxy":0,'
        '"Bxz":0,"Byx":0,"Byy":-1,"Byz":0,"calibration":"c1","lat":45.5,"heading":9}')
    assert isinstance(t, stream.Tensor) and t.seq == 7 and t.G[1][1] == -1
    assert t.lat == 45.5 and t.extra == {"heading": 9} and t.gap is False
    cases = {
        '{"class":"TMI","time":"x","field":55000.5,"quality":99}': (stream.Tmi, "field",
                                                                    55000.5),
        '{"class":"STATUS","counters":{"frames":3},"client":{"sent":1}}': (
            stream.Status, "counters", {"frames": 3}),
        '{"class":"SESSION","name":"s","state":"running","posture":2,"of":20}': (
            stream.Session, "of", 20),
        '{"class":"CALIBRATION","id":"c","method":"artificial","verdict":"pass"}': (
            stream.Calibration, "verdict", "pass"),
        '{"class":"DROPPED","lines":12}': (stream.Dropped, "lines", 12),
        '{"class":"ERROR","message":"unknown command"}': (stream.Error, "message",
                                                          "unknown command"),
        '{"class":"TARGET","id":3,"time":"2026-12-13T00:00:05.000Z","depth_m":0.8,'
        '"moment_Am2":[0.3,0.5,-0.8],"passes":2,"lat":52.1,"lon":5.2,"seq":4}': (
            stream.Target, "moment_Am2", [0.3, 0.5, -0.8]),
    }
    for text, (cls, member, value) in cases.items():
        line = tensorcal.parse_line(text)
        assert type(line) is cls and getattr(line, member) == value, text
    other = tensorcal.parse_line('{"class":"PLATFORM","roll":1.5}')
    assert other == {"class": "PLATFORM", "roll": 1.5}  # passed through as it came
    with pytest.raises(ValueError, match="not a stream line"):
        tensorcal.parse_line("[1, 2]")


@pytest.fixture
def daemon(tensorcald_bin, tmp_path):
    """tensorcald on a simulated rig, every port chosen by the kernel (port 0) and
    read back from its log, as tests/daemon_test.cc does; killed afterwards."""
    state = tmp_path / "state"
    config = tmp_path / "rig.toml"
    config.write_text(
        f'[daemon]\nstate_dir = "{state}"\n'
        '[adc]\ndriver = "sim"\nrate_hz = 200\n'
        '[platform]\ndriver = "sim"\nendpoint = "tcp://127.0.0.1:0"\n'
        '[tmi]\ndriver = "sim"\n'
        '[stream]\nlisten = "127.0.0.1:0"\noutput_rate_hz = 20\n'
        '[calibration]\nsession = ""\n')
    log = tmp_path / "log.txt"
    with open(log, "w") as err:
        proc = subprocess.Popen([tensorcald_bin, "--config", str(config)], stderr=err)
    try:
        port = None
        deadline = time.monotonic() + 30  # generous: the machine may be loaded
        while time.monotonic() < deadline and port is None:
            text = log.read_text()
            m = re.search(r"\(port (\d+)\)", text)
            if m and "ready:" in text:
                port = int(m.group(1))
            elif proc.poll() is not None:
                break
            time.sleep(0.05)
        assert port, f"tensorcald did not start:\n{log.read_text()}"
        yield port
    finally:
        proc.kill()
        proc.wait()


def test_a_running_daemon_streams_typed_lines_and_answers_status(daemon):
    with tensorcal.Stream("127.0.0.1", daemon, timeout=20) as s:
        first = next(s)
        assert isinstance(first, stream.Version) and first.proto == 1
        assert first.release.startswith("tensorcal ")
        tensors, tmis = [], []
        for line in s:
            if isinstance(line, stream.Tensor):
                tensors.append(line)
            elif isinstance(line, stream.Tmi):
                tmis.append(line)
            if len(tensors) >= 15 and tmis:
                break
        seqs = [t.seq for t in tensors]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        for t in tensors:
            g = t.G
            assert len(g) == 3 and all(len(r) == 3 for r in g)
            assert abs(g[0][0] + g[1][1] + g[2][2]) < 1e-3  # trace-free (4 decimals)
            assert g[0][1] == g[1][0] and g[0][2] == t.Bxz
            assert abs(t.tmi - math.hypot(*t.b)) < 1e-3
            assert t.calibration == ""  # no calibration in force yet
        assert 15000 < tmis[0].field < 120000

        status = s.status()
        assert isinstance(status, stream.Status)
        assert status.counters["frames"] > 0 and status.counters["tensors"] >= 15
        assert status.client["sent"] >= 16 and status.clients == 1
        after = next(s)  # the lines that came before STATUS are still delivered
        assert isinstance(after, (stream.Tensor, stream.Tmi))
        if isinstance(after, stream.Tensor):
            assert after.seq > seqs[-1]

        s.send({"cmd": "reboot"})
        error = next(line for line in s if isinstance(line, stream.Error))
        assert "unknown command" in error.message
