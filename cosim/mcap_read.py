"""MCAP run logs: the reader (:func:`read_log` -> :class:`RunLog`), also of logs cut off
without summary and footer (read in file order)."""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.writer import MCAP0_MAGIC as MCAP_MAGIC
from mcap.reader import NonSeekingReader, make_reader

from drillstring.cosim.mcap_schema import CLASSES, MESSAGES, SCALAR_TOPICS, TOPICS, McapLogError

@dataclass(frozen=True)
class RunLog:
    """Decoded content of a run log.

    ``series[topic][field]`` are 1-D arrays over the messages of a scalar topic (``sim_time``
    included); ``profiles[field]`` are (n_times, n_nodes) arrays with ``profile_time``;
    ``nodes`` is the decoded ``StringNodes`` message (or None); ``events``, ``spectra`` lists of
    messages; ``campbell`` and ``info`` messages or None; ``complete`` is False when the file has
    no summary (a run that was cut off); ``modal["q"]``, ``modal["qd"]`` (n_times, n) the modal
    coordinates at ``modal_time`` (topic ``/string/modal``) and ``attachments`` the attachments by
    name (bytes; ``profile.npz``: the FMU's shapes, :mod:`drillstring.fmu.reduce`).
    """

    series: dict[str, dict[str, np.ndarray]]
    profile_time: np.ndarray
    profiles: dict[str, np.ndarray]
    nodes: object | None
    events: list = field(default_factory=list)
    modal_time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    modal: dict = field(default_factory=dict)
    attachments: dict = field(default_factory=dict)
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
    if topic in ("/string/profile", "/string/modal"):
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
        reader = make_reader(f, validate_crcs=True) if complete else NonSeekingReader(f, validate_crcs=True)
        it = reader.iter_messages(log_time_order=False)
        while True:
            try:
                schema, channel, message = next(it)
            except StopIteration:
                break
            except (McapError, EOFError, struct.error):
                if complete:  # a log with its summary is not cut off: damaged bytes
                    raise
                break
            except Exception as exc:  # a chunk that does not decompress (zstd/lz4): damaged bytes
                raise McapLogError(f"log: {path}: corrupt MCAP data ({type(exc).__name__}: "
                                   f"{str(exc).splitlines()[0] if str(exc) else 'no detail'})") from None
            topic = channel.topic
            if topic not in TOPICS:
                continue
            dec = decoders.get(topic)
            if dec is None:
                dec = decoders[topic] = _fast_decoder(topic)
            msg = dec(message.data)
            if msg is None:
                try:
                    msg = CLASSES[TOPICS[topic]].FromString(message.data)
                except Exception as exc:  # protobuf DecodeError: damaged message bytes
                    raise McapLogError(f"log: {path}: corrupt {topic} message ({exc})") from None
            yield topic, msg


def read_log(path) -> RunLog:
    """Read a run log written by :class:`McapLog` (complete or cut off).

    Raises
    ------
    McapLogError
        If the file does not exist, is not an MCAP file (no MCAP magic bytes) or holds damaged
        data (a chunk that does not decompress, a message that does not decode); one line.
    """
    path = Path(path)
    if not path.is_file():
        raise McapLogError(f"log: got {str(path)!r}; expected an existing .mcap file")
    with open(path, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        raise McapLogError(f"log: got {str(path)!r}, which does not start with the MCAP magic bytes; "
                           f"expected an MCAP file written by `drillstring run`")
    rows: dict[str, list] = {t: [] for t in SCALAR_TOPICS}
    prof_rows, modal_rows, events, spectra = [], [], [], []
    nodes = campbell = info = None
    try:
        complete = _has_summary(path)
        for topic, msg in _iter_decoded(path, complete):
            if topic in rows:
                rows[topic].append(msg)
            elif topic == "/string/profile":
                prof_rows.append(msg)
            elif topic == "/string/modal":
                modal_rows.append(msg)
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
        attachments = _attachments(path, complete)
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
                  campbell=campbell, info=info, complete=complete,
                  modal_time=np.array([_get(m, "sim_time") for m in modal_rows], float),
                  modal={n: np.array([np.asarray(_get(m, n), float) for m in modal_rows]) for n in ("q", "qd")},
                  attachments=attachments)


def _attachments(path: Path, complete: bool) -> dict:
    """The attachments of the log by name; a truncated tail ends the scan quietly."""
    out = {}
    with open(path, "rb") as f:
        reader = make_reader(f) if complete else NonSeekingReader(f)
        it = reader.iter_attachments()
        while True:
            try:
                a = next(it)
            except StopIteration:
                break
            except (McapError, EOFError, struct.error):
                break
            out[a.name] = bytes(a.data)
    return out


def _get(msg, name):
    return msg[name] if isinstance(msg, dict) else getattr(msg, name)
