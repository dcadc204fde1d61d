"""MCAP run logs: the streaming writer (schemas in :mod:`drillstring.cosim.mcap_schema`).

Every message carries ``sim_time`` [s]; the MCAP ``log_time`` of a message is
``start_ns + round(sim_time * 1e9)`` [ns since the Unix epoch], ``start_ns`` being the
wall-clock start of the run.

The hot messages (scalar groups and profiles) are encoded directly with ``struct``/numpy into the
protobuf wire format (doubles as fixed64, arrays as packed repeated doubles), which any protobuf
decoder reads; the rest go through the generated classes. The writer finishes a chunk at least
every ``flush_interval`` seconds of wall time, so a run that is killed leaves a file whose complete
chunks the MCAP readers still read (:func:`drillstring.cosim.mcap_read.read_log` tolerates a missing summary
and footer).
"""
from __future__ import annotations

import struct
import time
from itertools import chain
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

from drillstring.cosim.mcap_schema import CLASSES, MESSAGES, SCALAR_TOPICS, TOPICS, McapLogError

def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b, n = n & 0x7F, n >> 7
        out.append(b | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _packed(num: int, values) -> bytes:
    raw = np.ascontiguousarray(values, dtype="<f8").tobytes()
    return bytes([(num << 3) | 2]) + _varint(len(raw)) + raw


class McapLog:
    """Streaming writer of a run log.

    Parameters
    ----------
    path : str or Path
        Output ``.mcap`` file (parent folders are created).
    start_ns : int, optional
        Wall-clock start of the run [ns since epoch]; default now.
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    chunk_size : int
        Chunk size [bytes] before a chunk is finished and written.
    flush_interval : float
        Longest wall time [s] between two finished chunks (bounds the loss of a killed run).
    """

    def __init__(self, path, start_ns: int | None = None, compression: str = "zstd",
                 chunk_size: int = 1 << 20, flush_interval: float = 1.0):
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}
        if compression not in comp:
            raise McapLogError(f"compression: got {compression!r}; expected one of {list(comp)}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.start_ns = time.time_ns() if start_ns is None else int(start_ns)
        self._file = open(self.path, "wb")
        self._w = Writer(self._file, chunk_size=chunk_size, compression=comp[compression])
        self._w.start(profile="", library="drillstring cosim.mcap_log")
        self._add_message = self._w.add_message  # bound once: this is the per-message hot path
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self._structs: dict[str, struct.Struct] = {}
        self._flush_interval = flush_interval
        self._last_flush = time.monotonic()
        self.n_values = 0  # scalar values written (for throughput figures)
        self._count = 0
        self.closed = False

    def _channel(self, topic: str) -> int:
        ch = self._channels.get(topic)
        if ch is None:
            if topic not in TOPICS:
                raise McapLogError(f"topic: got {topic!r}; expected one of {list(TOPICS)}")
            cls = CLASSES[TOPICS[topic]]
            sid = self._w.register_schema(cls.DESCRIPTOR.full_name, "protobuf",
                                          build_file_descriptor_set(cls).SerializeToString())
            ch = self._w.register_channel(topic, "protobuf", sid)
            self._channels[topic], self._seq[topic] = ch, 0
        return ch

    def _add(self, topic: str, sim_time: float, data: bytes) -> None:
        ch = self._channels.get(topic)
        if ch is None:
            ch = self._channel(topic)
        t_ns = self.start_ns + round(sim_time * 1e9)
        seq = self._seq[topic]
        self._add_message(ch, t_ns, data, t_ns, seq)
        self._seq[topic] = seq + 1
        self._count += 1
        if not self._count & 255 and time.monotonic() - self._last_flush > self._flush_interval:
            self.flush()

    def flush(self) -> None:
        """Finish the chunk in progress and flush it to disk."""
        self._w.flush()
        self._last_flush = time.monotonic()

    def scalars(self, topic: str, sim_time: float, values) -> None:
        """Write a scalar group: ``values`` are the fields after ``sim_time`` in schema order."""
        enc = self._structs.get(topic)
        if enc is None:
            if topic not in SCALAR_TOPICS:
                raise McapLogError(f"topic: got {topic!r}; expected one of {list(SCALAR_TOPICS)}")
            fields = MESSAGES[TOPICS[topic]][1]
            enc = (struct.Struct("<" + "Bd" * len(fields)).pack,
                   tuple((n << 3) | 1 for n in range(1, len(fields) + 1)), len(fields) - 1)
            self._structs[topic] = enc
        pack, tags, n = enc
        if len(values) != n:
            fields = MESSAGES[TOPICS[topic]][1]
            raise McapLogError(f"{topic}: got {len(values)} values; expected {n} "
                               f"({', '.join(f[0] for f in fields[1:])})")
        self._add(topic, sim_time, pack(*chain.from_iterable(zip(tags, (sim_time, *values)))))
        self.n_values += n + 1

    def profile(self, sim_time: float, lateral, contact_force, axial_force, torque) -> None:
        """Write one ``StringProfile`` (arrays aligned with the nodes of :meth:`nodes`)."""
        data = struct.pack("<Bd", 9, sim_time) + b"".join(
            _packed(n, a) for n, a in enumerate((lateral, contact_force, axial_force, torque), 2))
        self._add("/string/profile", sim_time, data)
        self.n_values += 1 + 4 * len(lateral)

    def modal(self, sim_time: float, q, qd) -> None:
        """Write one ``StringModal`` (the FMU's modal coordinates and velocities)."""
        data = struct.pack("<Bd", 9, sim_time) + _packed(2, q) + _packed(3, qd)
        self._add("/string/modal", sim_time, data)
        self.n_values += 1 + 2 * len(q)

    def attachment(self, name: str, data: bytes, sim_time: float = 0.0,
                   media_type: str = "application/octet-stream") -> None:
        """Write an MCAP attachment (e.g. the FMU's ``profile.npz``), in the data section so that a
        log cut off later still holds it."""
        t_ns = self.start_ns + round(sim_time * 1e9)
        self._w.add_attachment(create_time=t_ns, log_time=t_ns, name=name, media_type=media_type, data=bytes(data))

    def message(self, topic: str, sim_time: float, **fields) -> None:
        """Write any message of ``TOPICS[topic]`` from keyword fields (slow path)."""
        msg = CLASSES[TOPICS[topic]](sim_time=sim_time, **fields)
        self._add(topic, sim_time, msg.SerializeToString())

    def nodes(self, md, clearance=None, node_index=None, sim_time: float = 0.0) -> None:
        """Write ``/string/nodes`` once, before any profile."""
        md = np.asarray(md, float)
        self.message("/string/nodes", sim_time, md=md.tolist(),
                     clearance=(np.zeros_like(md) if clearance is None
                                else np.asarray(clearance, float)).tolist(),
                     node_index=[] if node_index is None else [int(i) for i in node_index])

    def event(self, sim_time: float, kind: str, text: str, level: int = 2, name: str = "") -> None:
        """Write an ``Event`` (foxglove.Log-compatible fields plus ``sim_time`` and ``kind``)."""
        t_ns = self.start_ns + int(round(sim_time * 1e9))
        msg = CLASSES["Event"](timestamp={"seconds": t_ns // 10**9, "nanos": t_ns % 10**9},
                               level=level, message=text, name=name, sim_time=sim_time, kind=kind)
        self._add("/events", sim_time, msg.SerializeToString())

    def metadata(self, name: str, data: dict[str, str]) -> None:
        """Write an MCAP metadata record (string key/value pairs)."""
        self._w.add_metadata(name, {k: str(v) for k, v in data.items()})

    def close(self) -> None:
        """Write the summary and footer and close the file (idempotent)."""
        if not self.closed:
            self._w.finish()
            self._file.close()
            self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
