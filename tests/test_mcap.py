"""MCAP logs: schemas, round trip through mcap's own protobuf decoder, cut-off runs."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader
from mcap_protobuf.decoder import DecoderFactory

from drillstring.cosim.mcap_log import McapLog
from drillstring.cosim.mcap_read import read_log
from drillstring.cosim.mcap_schema import CLASSES, MESSAGES, PROTO_PATH, TOPICS, McapLogError, proto_text

START = 1_700_000_000_000_000_000


def _write_small(path, n=200, h=1e-3):
    md = np.array([10.0, 250.5, 1999.0])
    with McapLog(path, start_ns=START, chunk_size=4096) as log:
        log.message("/run/info", 0.0, case_name="c", step=h)
        log.nodes(md, clearance=[0.01, 0.02, 0.03], node_index=[1, 20, 300])
        for k in range(n):
            t = k * h
            log.scalars("/bit", t, (1.0 + k, -2.5, 3e4, 1e-3 * k, 0.0, 0.25))
            log.scalars("/surface", t, (2.0, 2.1, 5e3 + k, 0.0))
            log.scalars("/hook", t, (1e6, 4e4, 10.0 * k))
            log.profile(t, md * 1e-6 * k, md * 0 + k, -md, md * 2)
        log.event(0.1, "stick_start", "bit stuck", level=3, name="detector")
    return md


def test_proto_file_is_generated_from_the_one_definition():
    assert PROTO_PATH.read_text() == proto_text()


def test_every_message_has_sim_time_and_every_topic_a_schema():
    for topic, name in TOPICS.items():
        fields = [f[0] for f in MESSAGES[name][1]]
        assert "sim_time" in fields, name
        assert CLASSES[name].DESCRIPTOR.full_name == f"drillstring.v1.{name}"


def test_event_fields_1_to_6_match_foxglove_log():
    fields = {f.name: (f.number, f.type) for f in CLASSES["Event"].DESCRIPTOR.fields}
    # foxglove.Log: timestamp=1 (message), level=2 (enum), message=3, name=4, file=5 (string),
    # line=6 (fixed32)
    assert fields["timestamp"][0] == 1 and fields["level"][0] == 2
    assert [fields[n][0] for n in ("message", "name", "file", "line")] == [3, 4, 5, 6]
    assert fields["line"][1] == 7  # TYPE_FIXED32


def test_round_trip_with_mcap_protobuf_decoder(tmp_path):
    path = tmp_path / "a.mcap"
    md = _write_small(path)
    got = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 200 * 4 + 3
        for schema, channel, message, msg in reader.iter_decoded_messages():
            assert schema.name == f"drillstring.v1.{TOPICS[channel.topic]}"
            assert message.log_time == START + round(msg.sim_time * 1e9)
            got.setdefault(channel.topic, []).append(msg)
    bit = got["/bit"]
    assert [m.omega for m in bit] == [1.0 + k for k in range(200)]
    assert bit[7].tob == -2.5 and bit[7].ssi == 0.25 and bit[7].lateral == 7e-3
    prof = got["/string/profile"][5]
    np.testing.assert_array_equal(prof.lateral, md * 1e-6 * 5)
    np.testing.assert_array_equal(prof.axial_force, -md)
    nodes = got["/string/nodes"][0]
    assert list(nodes.md) == list(md) and list(nodes.node_index) == [1, 20, 300]
    ev = got["/events"][0]
    assert ev.kind == "stick_start" and ev.level == 3 and ev.sim_time == 0.1
    assert ev.timestamp.seconds * 10**9 + ev.timestamp.nanos == START + 100_000_000


def test_read_log_equals_the_written_values(tmp_path):
    path = tmp_path / "a.mcap"
    md = _write_small(path)
    log = read_log(path)
    assert log.complete
    np.testing.assert_array_equal(log.series["/bit"]["omega"], 1.0 + np.arange(200))
    np.testing.assert_array_equal(log.series["/hook"]["contact_force_max"], 10.0 * np.arange(200))
    assert log.profiles["torque"].shape == (200, 3)
    np.testing.assert_array_equal(log.profiles["contact_force"][:, 1], np.arange(200.0))
    assert list(log.nodes.md) == list(md)
    assert log.info.case_name == "c"


def test_bad_topic_and_value_count_are_named(tmp_path):
    with McapLog(tmp_path / "b.mcap") as log:
        with pytest.raises(McapLogError, match="topic: got '/nope'"):
            log.scalars("/nope", 0.0, (1.0,))
        with pytest.raises(McapLogError, match="/bit: got 2 values; expected 6"):
            log.scalars("/bit", 0.0, (1.0, 2.0))
    with pytest.raises(McapLogError, match="expected an existing .mcap file"):
        read_log(tmp_path / "missing.mcap")


WRITER = textwrap.dedent("""
    import sys, time
    import numpy as np
    from drillstring.cosim.mcap_log import McapLog
    log = McapLog(sys.argv[1], start_ns=0, chunk_size=1 << 16, flush_interval=0.05)
    log.nodes([1.0, 2.0])
    k = 0
    while True:
        t = k * 1e-3
        log.scalars("/bit", t, (float(k), 0.0, 0.0, 0.0, 0.0, 0.0))
        log.profile(t, np.array([k, k]), np.zeros(2), np.zeros(2), np.zeros(2))
        if k == 2000:
            print("ready", flush=True)
        k += 1
        time.sleep(1e-5)
""")


def _bit_values_on_disk(path) -> list[float]:
    """``/bit`` omegas decodable from the file as it is on disk (no summary, no footer), with mcap's
    own non-seeking reader and the protobuf decoder, in file order."""
    values = []
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        try:  # log_time_order would buffer everything before the cut tail
            for _, channel, _, msg in reader.iter_decoded_messages(log_time_order=False):
                if channel.topic == "/bit":
                    values.append(msg.omega)
        except Exception:  # the tail after the last complete chunk may be cut mid-record
            pass
    return values


def test_killed_writer_leaves_a_file_mcap_reads(tmp_path):
    path = tmp_path / "killed.mcap"
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    p = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE,
                         env=env, text=True)
    with p.stdout:
        assert p.stdout.readline().strip() == "ready"
    # wait (on the condition, however loaded the machine) until the periodic flushes have put
    # more than 2000 messages in complete chunks on disk; the writer never flushes explicitly
    deadline = time.monotonic() + 120.0
    while len(_bit_values_on_disk(path)) <= 2000 and time.monotonic() < deadline:
        time.sleep(0.02)
    p.send_signal(signal.SIGKILL)
    p.wait()
    values = _bit_values_on_disk(path)
    assert len(values) > 2000
    assert values == [float(k) for k in range(len(values))]  # complete chunks, in order
    log = read_log(path)
    assert not log.complete
    assert len(log.series["/bit"]["omega"]) == len(values)
