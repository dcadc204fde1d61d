"""MCAP run logs with versioned protobuf schemas (package ``drillstring.v1``).

One Python definition (:data:`MESSAGES`) gives both the protobuf descriptors used to write and
read the log and the ``.proto`` text kept in ``cosim/proto/drillstring_v1.proto`` for
documentation (:func:`proto_text`; a test keeps the file in sync). No ``protoc`` is needed.

Topics and their message types are fixed in :data:`TOPICS`. Every message carries ``sim_time``
[s]; the MCAP ``log_time`` of a message is ``start_ns + round(sim_time * 1e9)`` [ns since the Unix
epoch], ``start_ns`` being the wall-clock start of the run.

The hot messages (scalar groups and profiles) are encoded directly with ``struct``/numpy into the
protobuf wire format (doubles as fixed64, arrays as packed repeated doubles), which any protobuf
decoder reads; the rest go through the generated classes. The writer finishes a chunk at least
every ``flush_interval`` seconds of wall time, so a run that is killed leaves a file whose complete
chunks the MCAP readers still read (:func:`read_log` tolerates a missing summary and footer).
"""
from __future__ import annotations

import struct
import time
from itertools import chain
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

PACKAGE = "drillstring.v1"
PROTO_FILE = "drillstring/v1/drillstring.proto"
PROTO_PATH = Path(__file__).with_name("proto") / "drillstring_v1.proto"

# Field: (name, type, unit, meaning); a type ending in "[]" is repeated. Types: double, int32,
# fixed32, string, Level (enum of Event), Timestamp (google.protobuf.Timestamp), or a message name.
MESSAGES: dict[str, tuple[str, list[tuple[str, str, str, str]]]] = {
    "BitState": ("Bit quantities (topic /bit).", [
        ("sim_time", "double", "s", "simulated time"),
        ("omega", "double", "rad/s", "bit angular speed about the string axis"),
        ("tob", "double", "N m", "torque on bit"),
        ("wob", "double", "N", "weight on bit, compression positive"),
        ("lateral", "double", "m", "lateral (radial) displacement of the bit from the hole axis"),
        ("axial", "double", "m", "axial bit displacement from the quasi-static state, downhole +"),
        ("ssi", "double", "1", "stick-slip index (omega_max - omega_min) / (2 omega_mean)"),
    ]),
    "SurfaceState": ("Top-drive / surface quantities (topic /surface).", [
        ("sim_time", "double", "s", "simulated time"),
        ("omega", "double", "rad/s", "surface (top-drive) angular speed"),
        ("omega_set", "double", "rad/s", "speed set-point from the scenario"),
        ("torque", "double", "N m", "surface torque transmitted to the string"),
        ("torque_motor", "double", "N m", "motor torque command (0 in imposed-speed mode)"),
    ]),
    "HookState": ("Hook and contact summary (topic /hook).", [
        ("sim_time", "double", "s", "simulated time"),
        ("hook_load", "double", "N", "hook load (string tension at surface)"),
        ("wob_set", "double", "N", "WOB set-point from the scenario"),
        ("contact_force_max", "double", "N", "largest wall contact force along the string"),
    ]),
    "StringNodes": ("Output nodes of the profiles, written once (topic /string/nodes).", [
        ("sim_time", "double", "s", "simulated time (start of run)"),
        ("md", "double[]", "m", "measured depth of each profile node"),
        ("clearance", "double[]", "m", "radial clearance at each profile node (0 if unknown)"),
        ("node_index", "int32[]", "1", "mesh node index of each profile node"),
    ]),
    "StringProfile": ("Profiles along the string at the nodes of /string/nodes "
                      "(topic /string/profile).", [
        ("sim_time", "double", "s", "simulated time"),
        ("lateral", "double[]", "m", "lateral (radial) displacement from the hole axis"),
        ("contact_force", "double[]", "N", "wall contact normal force"),
        ("axial_force", "double[]", "N", "axial force, tension positive"),
        ("torque", "double[]", "N m", "torque in the string"),
    ]),
    "Event": ("Run events (topic /events); fields 1-6 are those of foxglove.Log.", [
        ("timestamp", "Timestamp", "ns", "log time: run start + sim_time"),
        ("level", "Level", "1", "severity: 0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal"),
        ("message", "string", "", "human-readable text"),
        ("name", "string", "", "source of the event (unit or detector name)"),
        ("file", "string", "", "source file (empty)"),
        ("line", "fixed32", "1", "source line (0)"),
        ("sim_time", "double", "s", "simulated time"),
        ("kind", "string", "", "stick_start, stick_end, bit_bounce, solver_trouble, interrupted, "
                               "run_start, run_end"),
    ]),
    "CampbellBranch": ("One tracked branch of the Campbell diagram.", [
        ("branch", "int32", "1", "branch index in campbell.json"),
        ("f_hz", "double[]", "Hz", "damped frequency at each speed of CampbellResult.speeds_rpm"),
        ("alpha", "double[]", "1/s", "real part / 2 pi of the eigenvalue (> 0: unstable)"),
        ("type", "string[]", "", "F, T or L at each speed"),
        ("whirl", "string[]", "", "forward / backward at each speed"),
    ]),
    "CampbellResult": ("Campbell prediction used by the run (topic /campbell).", [
        ("sim_time", "double", "s", "simulated time (0: written at start)"),
        ("speeds_rpm", "double[]", "rpm", "rotary speeds of the diagram"),
        ("branches", "CampbellBranch[]", "", "tracked branches"),
        ("critical_rpm", "double[]", "rpm", "critical speeds (all branches and orders)"),
    ]),
    "SpectrumPeak": ("A spectral peak matched to a Campbell branch.", [
        ("frequency_hz", "double", "Hz", "peak frequency"),
        ("psd", "double", "unit^2/Hz", "power spectral density at the peak"),
        ("branch", "int32", "1", "matched Campbell branch (-1: none)"),
        ("campbell_f_hz", "double", "Hz", "frequency of the matched branch at the run's speed"),
        ("type", "string", "", "type of the matched branch (F, T, L)"),
        ("rel_error", "double", "1", "(frequency - campbell_f_hz) / campbell_f_hz"),
    ]),
    "Spectrum": ("Welch spectrum of one logged signal (topic /spectra).", [
        ("sim_time", "double", "s", "end of the analysed window"),
        ("signal", "string", "", "signal name, e.g. bit.omega or lateral@1234.5"),
        ("unit", "string", "", "unit of the signal"),
        ("frequency_hz", "double[]", "Hz", "frequencies"),
        ("psd", "double[]", "unit^2/Hz", "one-sided power spectral density"),
        ("peaks", "SpectrumPeak[]", "", "dominant peaks"),
        ("rpm", "double", "rpm", "operating speed the peaks were matched at"),
    ]),
    "RunInfo": ("Run description, written once (topic /run/info).", [
        ("sim_time", "double", "s", "simulated start time t0"),
        ("case_name", "string", "", "case name or path"),
        ("scenario", "string", "", "scenario name"),
        ("fmu", "string", "", "FMU file"),
        ("step", "double", "s", "communication step h"),
        ("duration", "double", "s", "simulated duration"),
        ("start_unix_ns", "int64", "ns", "wall-clock start of the run"),
        ("schema_version", "string", "", "drillstring.v1"),
        ("drive", "string", "", "speed, pi or soft_torque"),
    ]),
}
LEVELS = ("UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL")
TOPICS = {"/bit": "BitState", "/surface": "SurfaceState", "/hook": "HookState",
          "/string/nodes": "StringNodes", "/string/profile": "StringProfile", "/events": "Event",
          "/campbell": "CampbellResult", "/spectra": "Spectrum", "/run/info": "RunInfo"}
SCALAR_TOPICS = ("/bit", "/surface", "/hook")
_SCALAR = {"double": 1, "int32": 5, "int64": 3, "fixed32": 7, "string": 9, "bool": 8}
_FDT = descriptor_pb2.FieldDescriptorProto


def _file_descriptor() -> descriptor_pb2.FileDescriptorProto:
    fd = descriptor_pb2.FileDescriptorProto(name=PROTO_FILE, package=PACKAGE, syntax="proto3")
    fd.dependency.append("google/protobuf/timestamp.proto")
    for mname, (_, fields) in MESSAGES.items():
        msg = fd.message_type.add(name=mname)
        if mname == "Event":
            enum = msg.enum_type.add(name="Level")
            for i, lv in enumerate(LEVELS):
                enum.value.add(name=lv, number=i)
        for num, (fname, ftype, _, _) in enumerate(fields, start=1):
            base = ftype.removesuffix("[]")
            f = msg.field.add(name=fname, number=num, json_name=fname)
            f.label = _FDT.LABEL_REPEATED if ftype.endswith("[]") else _FDT.LABEL_OPTIONAL
            if base in _SCALAR:
                f.type = _SCALAR[base]
            elif base == "Level":
                f.type, f.type_name = _FDT.TYPE_ENUM, f".{PACKAGE}.Event.Level"
            elif base == "Timestamp":
                f.type, f.type_name = _FDT.TYPE_MESSAGE, ".google.protobuf.Timestamp"
            else:
                f.type, f.type_name = _FDT.TYPE_MESSAGE, f".{PACKAGE}.{base}"
    return fd


def _build_classes() -> dict[str, type]:
    pool = descriptor_pool.DescriptorPool()
    ts = descriptor_pb2.FileDescriptorProto()
    timestamp_pb2.DESCRIPTOR.CopyToProto(ts)
    pool.Add(ts)
    pool.Add(_file_descriptor())
    return {m: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{PACKAGE}.{m}"))
            for m in MESSAGES}


CLASSES = _build_classes()


def proto_text() -> str:
    """Return the ``.proto`` text of the schema (the documentation copy of :data:`MESSAGES`)."""
    out = ['// Generated from cosim/mcap_log.py MESSAGES; do not edit by hand.',
           'syntax = "proto3";', f"package {PACKAGE};", "",
           'import "google/protobuf/timestamp.proto";', ""]
    for mname, (doc, fields) in MESSAGES.items():
        out += [f"// {doc}", f"message {mname} {{"]
        if mname == "Event":
            out += ["  enum Level {"] + [f"    {lv} = {i};" for i, lv in enumerate(LEVELS)] + ["  }"]
        for num, (fname, ftype, unit, meaning) in enumerate(fields, start=1):
            base = ftype.removesuffix("[]")
            base = "google.protobuf.Timestamp" if base == "Timestamp" else base
            rep = "repeated " if ftype.endswith("[]") else ""
            unit_s = f" [{unit}]" if unit else ""
            out.append(f"  {rep}{base} {fname} = {num};  // {meaning}{unit_s}")
        out += ["}", ""]
    return "\n".join(out)


class McapLogError(ValueError):
    """A log that cannot be written or read; the message names the file and the problem."""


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


@dataclass(frozen=True)
class RunLog:
    """Decoded content of a run log.

    ``series[topic][field]`` are 1-D arrays over the messages of a scalar topic (``sim_time``
    included); ``profiles[field]`` are (n_times, n_nodes) arrays with ``profile_time``;
    ``nodes`` is the decoded ``StringNodes`` message (or None); ``events``, ``spectra`` lists of
    messages; ``campbell`` and ``info`` messages or None; ``complete`` is False when the file has
    no summary (a run that was cut off).
    """

    series: dict[str, dict[str, np.ndarray]]
    profile_time: np.ndarray
    profiles: dict[str, np.ndarray]
    nodes: object | None
    events: list = field(default_factory=list)
    spectra: list = field(default_factory=list)
    campbell: object | None = None
    info: object | None = None
    complete: bool = True


def _has_summary(path: Path) -> bool:
    with open(path, "rb") as f:
        try:
            summary = make_reader(f).get_summary()
        except (McapError, EOFError, struct.error):
            return False
    return summary is not None and len(summary.chunk_indexes) > 0


def _fast_decoder(topic: str):
    """Decoder of the layouts written by :meth:`McapLog.scalars` / :meth:`McapLog.profile`,
    returning None when the bytes do not have that layout (then protobuf decodes them)."""
    fields = MESSAGES[TOPICS[topic]][1]
    if topic in SCALAR_TOPICS:
        st = struct.Struct("<" + "Bd" * len(fields))
        tags = tuple((n << 3) | 1 for n in range(1, len(fields) + 1))

        def dec(data: bytes):
            if len(data) != st.size:
                return None
            v = st.unpack(data)
            if v[0::2] != tags:
                return None
            return dict(zip((f[0] for f in fields), v[1::2]))
        return dec
    if topic == "/string/profile":
        def dec(data: bytes):
            if len(data) < 9 or data[0] != 9:
                return None
            out, pos = {"sim_time": struct.unpack_from("<d", data, 1)[0]}, 9
            for num, (name, *_rest) in enumerate(fields[1:], start=2):
                if pos >= len(data) or data[pos] != (num << 3) | 2:
                    return None
                pos, length, shift = pos + 1, 0, 0
                while True:
                    b = data[pos]
                    length |= (b & 0x7F) << shift
                    pos, shift = pos + 1, shift + 7
                    if not b & 0x80:
                        break
                out[name] = np.frombuffer(data, "<f8", length // 8, pos)
                pos += length
            return out if pos == len(data) else None
        return dec
    return lambda data: None


def _iter_decoded(path: Path, complete: bool):
    """``(topic, decoded)`` in file order; a truncated tail (killed writer) ends the iteration
    quietly. ``decoded`` is a dict for the fast layouts, else a protobuf message."""
    decoders: dict[str, object] = {}
    with open(path, "rb") as f:
        reader = make_reader(f) if complete else NonSeekingReader(f)
        it = reader.iter_messages(log_time_order=False)
        while True:
            try:
                schema, channel, message = next(it)
            except StopIteration:
                break
            except (McapError, EOFError, struct.error):
                break
            topic = channel.topic
            if topic not in TOPICS:
                continue
            dec = decoders.get(topic)
            if dec is None:
                dec = decoders[topic] = _fast_decoder(topic)
            msg = dec(message.data)
            yield topic, (msg if msg is not None else
                          CLASSES[TOPICS[topic]].FromString(message.data))


def read_log(path) -> RunLog:
    """Read a run log written by :class:`McapLog` (complete or cut off).

    Raises
    ------
    McapLogError
        If the file does not exist or is not an MCAP file.
    """
    path = Path(path)
    if not path.is_file():
        raise McapLogError(f"log: got {str(path)!r}; expected an existing .mcap file")
    rows: dict[str, list] = {t: [] for t in SCALAR_TOPICS}
    prof_rows, events, spectra = [], [], []
    nodes = campbell = info = None
    try:
        complete = _has_summary(path)
        for topic, msg in _iter_decoded(path, complete):
            if topic in rows:
                rows[topic].append(msg)
            elif topic == "/string/profile":
                prof_rows.append(msg)
            elif topic == "/string/nodes":
                nodes = msg
            elif topic == "/events":
                events.append(msg)
            elif topic == "/spectra":
                spectra.append(msg)
            elif topic == "/campbell":
                campbell = msg
            elif topic == "/run/info":
                info = msg
    except McapError as exc:
        raise McapLogError(f"log: {path}: not a readable MCAP file ({exc})") from None
    series = {}
    for topic, msgs in rows.items():
        names = [f[0] for f in MESSAGES[TOPICS[topic]][1]]
        series[topic] = {n: np.array([_get(m, n) for m in msgs], float) for n in names}
    prof_names = [f[0] for f in MESSAGES["StringProfile"][1][1:]]
    n_nodes = len(nodes.md) if nodes is not None else (len(_get(prof_rows[0], "lateral"))
                                                      if prof_rows else 0)
    profiles = {n: (np.array([np.asarray(_get(m, n), float) for m in prof_rows])
                    if prof_rows else np.zeros((0, n_nodes))) for n in prof_names}
    return RunLog(series=series, profile_time=np.array([_get(m, "sim_time") for m in prof_rows],
                                                       float),
                  profiles=profiles, nodes=nodes, events=events, spectra=spectra,
                  campbell=campbell, info=info, complete=complete)


def _get(msg, name):
    return msg[name] if isinstance(msg, dict) else getattr(msg, name)
