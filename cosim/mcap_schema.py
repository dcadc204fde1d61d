"""Versioned protobuf schemas of the run logs (package ``drillstring.v1``).

One Python definition (:data:`MESSAGES`) gives both the protobuf descriptors used to write and
read the log and the ``.proto`` text kept in ``cosim/proto/drillstring_v1.proto`` for
documentation (:func:`proto_text`; a test keeps the file in sync). No ``protoc`` is needed.
Topics and their message types are fixed in :data:`TOPICS`. Writer: :mod:`drillstring.cosim.mcap_log`;
reader: :mod:`drillstring.cosim.mcap_read`.
"""
from __future__ import annotations

from pathlib import Path

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2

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
    "StringModal": ("Modal coordinates of the FMU at the profile times (topic /string/modal): with "
                    "the shapes of the attachment profile.npz they give the whole string.", [
        ("sim_time", "double", "s", "simulated time"),
        ("q", "double[]", "1", "modal coordinates q_1..q_n (mass-normalised)"),
        ("qd", "double[]", "1/s", "modal velocities qd_1..qd_n"),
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
          "/string/nodes": "StringNodes", "/string/profile": "StringProfile",
          "/string/modal": "StringModal", "/events": "Event",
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
    out = ['// Generated from cosim/mcap_schema.py MESSAGES; do not edit by hand.',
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
