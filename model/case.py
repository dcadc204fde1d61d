"""The case schema: validated, frozen :class:`Case` with SI values.

The format is documented key by key in ``docs/case-format.md``. Every model is frozen and
forbids unknown keys. Quantities may carry units (see :mod:`drillstring.model.units`); they are converted
to SI on validation. Reading a TOML file, the example cases and the one-line error messages
(``"<field path>: got <value>; expected <what>"``, :class:`CaseError`) are in
:mod:`drillstring.model.case_load`.
"""
from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, model_validator

from drillstring.model.mesh import DOF, DofName
from drillstring.model.units import RAD_PER_S_PER_RPM, CaseError, Text, to_si, to_si_array

#: Relative tolerance on lengths when comparing the string with the well [-].
LENGTH_RTOL = 1e-9
#: Largest mesh a case may ask for [elements]: 20 km of string at 0.1 m (paper-3d has 1813).
#: Beyond it the mesh arrays alone (and the sparse matrices, ~1 kB per element) exceed memory.
MAX_ELEMENTS = 200_000


def _si(dimension: str) -> BeforeValidator:
    return BeforeValidator(lambda v: to_si(v, dimension))


#: Shortest piece of string between two nodes (a component body, a tool joint, a body part
#: beside a blade) and finest mesh [m]. A shorter beam element is no beam: its bending
#: stiffness E I / L^3 exceeds that of a 1 m neighbour by more than 1e9 and the solve loses
#: every digit (a 1e-9 m tool joint made the Newton solve stall; 1e-300 m gave inf).
MIN_PIECE = 1.0e-3
#: Thinnest wall (outer minus inner diameter) [m]: a 1 mm wall (0.5 mm each side).
MIN_WALL = 1.0e-3
#: Deepest well (survey MD, section bottom) [m]: several times the longest wells drilled (~15 km).
MAX_DEPTH = 1.0e5
#: Widest hole section [m].
MAX_HOLE = 10.0

Length = Annotated[float, _si("length")]
PosLength = Annotated[float, _si("length"), Field(gt=0)]
PieceLength = Annotated[float, _si("length"), Field(ge=MIN_PIECE)]
NonNegLength = Annotated[float, _si("length"), Field(ge=0)]
NonNeg = Annotated[float, _si("dimensionless"), Field(ge=0)]
#: Coulomb friction coefficient: measured drillstring values are 0.1-0.5; above 2 is no friction law.
Friction = Annotated[float, _si("dimensionless"), Field(ge=0, le=2.0)]


class _Missing:
    """The "got" of a required key that is absent (printed as "nothing")."""

    def __str__(self) -> str:
        return "nothing"


_MISSING = _Missing()


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


# --------------------------------------------------------------------------- well
class Survey(_Model):
    """Survey stations, SI: ``md`` [m], ``inc``, ``azi`` [rad]. Input keys ``md_unit``
    (default m) and ``angle_unit`` (required on input) give the units of plain numbers."""

    md: tuple[float, ...]
    inc: tuple[float, ...]
    azi: tuple[float, ...]
    md_unit: Literal["m"] = "m"
    angle_unit: Literal["rad"] = "rad"

    @model_validator(mode="before")
    @classmethod
    def _convert(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        data = dict(data)
        if "angle_unit" not in data:
            raise CaseError("angle_unit", _MISSING, "'deg' or 'rad' (survey angles have no default unit)")
        md_unit, angle_unit = data.pop("md_unit", "m"), data.pop("angle_unit")
        for key in ("md", "inc", "azi"):
            if key not in data:
                raise CaseError(key, _MISSING, "a list of numbers")
        for key, unit, dim in (("md_unit", md_unit, "length"), ("angle_unit", angle_unit, "angle")):
            try:
                to_si(f"1 {unit}", dim, key)
            except CaseError as err:
                raise CaseError(key, unit, f"a unit of {dim} ({err.expected.rpartition('; ')[2]})") from None
        data["md"] = tuple(to_si_array(data["md"], "length", "md", md_unit))
        data["inc"] = tuple(to_si_array(data["inc"], "angle", "inc", angle_unit))
        data["azi"] = tuple(to_si_array(data["azi"], "angle", "azi", angle_unit))
        return data

    @model_validator(mode="after")
    def _check(self) -> "Survey":
        md, inc = np.asarray(self.md), np.asarray(self.inc)
        n = md.size
        if n < 2:
            raise CaseError("md", list(self.md), "at least 2 survey stations")
        for key in ("inc", "azi"):
            if len(getattr(self, key)) != n:
                raise CaseError(key, Text(f"{len(getattr(self, key))} values"),
                                f"{n} values, one per md station")
        if md[0] != 0.0:
            raise CaseError("md[0]", md[0], "0 m (the survey starts at the surface, MD 0)")
        if md[-1] > MAX_DEPTH:
            raise CaseError(f"md[{n - 1}]", md[-1], f"<= {MAX_DEPTH:g} m (the deepest well accepted)")
        bad = np.flatnonzero(np.diff(md) <= 0.0)
        if bad.size:
            k = int(bad[0]) + 1
            raise CaseError(f"md[{k}]", md[k], f"> md[{k - 1}] = {md[k - 1]:.6g} m (MD strictly increasing)")
        bad = np.flatnonzero(np.abs(np.asarray(self.azi)) > 2.0 * math.pi)
        if bad.size:
            k = int(bad[0])
            raise CaseError(f"azi[{k}]", Text(f"{math.degrees(self.azi[k]):.6g} deg"), "an azimuth in [-360, 360] deg")
        bad = np.flatnonzero((inc < 0.0) | (inc > math.pi))
        if bad.size:
            k = int(bad[0])
            raise CaseError(f"inc[{k}]", Text(f"{math.degrees(inc[k]):.6g} deg"), "an inclination in [0, 180] deg")
        return self


class Section(_Model):
    """Well section from the previous section's bottom (or MD 0) down to ``bottom_md``."""

    kind: Literal["casing", "open_hole"]
    name: str = ""
    bottom_md: Annotated[float, _si("length"), Field(gt=0, le=MAX_DEPTH)]
    inner_diameter: Annotated[float, _si("length"), Field(gt=0, le=MAX_HOLE)]
    mu_s: Friction | None = None  # default: contact.mu_s
    mu_d: Friction | None = None  # default: mu_s * contact.mu_d / contact.mu_s

    @model_validator(mode="after")
    def _check(self) -> "Section":
        if self.mu_s is not None and self.mu_d is not None and self.mu_d > self.mu_s:
            raise CaseError("mu_d", self.mu_d, f"<= mu_s = {self.mu_s:.6g} (dynamic below static)")
        return self


class Well(_Model):
    survey: Survey
    survey_file: str | None = None  # informational: where the survey was read from
    sections: tuple[Section, ...] = Field(min_length=1)

    @model_validator(mode="after")
    def _check(self) -> "Well":
        for k in range(1, len(self.sections)):
            lo, hi = self.sections[k - 1].bottom_md, self.sections[k].bottom_md
            if hi <= lo:
                raise CaseError(f"sections[{k}].bottom_md", hi,
                                f"> sections[{k - 1}].bottom_md = {lo:.6g} m (sections listed downwards)")
        return self

    @property
    def depth(self) -> float:
        """Usable well depth [m]: the smaller of the last survey MD and the last section bottom."""
        return min(self.survey.md[-1], self.sections[-1].bottom_md)


# --------------------------------------------------------------------------- string
def _check_wall(m) -> None:
    if m.inner_diameter > m.outer_diameter - MIN_WALL:
        raise CaseError("inner_diameter", m.inner_diameter,
                        f"< outer_diameter = {m.outer_diameter:.6g} m, by at least {MIN_WALL * 1e3:g} mm (the wall)")


class ToolJoint(_Model):
    length: PieceLength
    outer_diameter: PosLength
    inner_diameter: NonNegLength

    @model_validator(mode="after")
    def _check(self) -> "ToolJoint":
        _check_wall(self)
        return self


class Component(_Model):
    """One string component (repeated ``count`` times), listed from the bit upward.

    One joint is a body of ``length`` with, if given, a tool joint at its upper end; the
    joint length is ``length + tool_joint.length``.
    """

    kind: Literal["bit", "collar", "stabilizer", "pipe", "heavy_weight", "sub"]
    name: str = ""
    length: PieceLength
    outer_diameter: PosLength
    inner_diameter: NonNegLength
    blade_diameter: PosLength | None = None
    blade_position: NonNegLength | None = None  # from the lower end; default: stabilizer mid, bit face
    tool_joint: ToolJoint | None = None
    count: int = Field(default=1, ge=1, le=1_000_000)
    max_element_length: PieceLength | None = None  # overrides mesh.max_element_length

    @model_validator(mode="after")
    def _check(self) -> "Component":
        _check_wall(self)
        if self.blade_diameter is None and self.blade_position is not None:
            raise CaseError("blade_position", self.blade_position, "no blade_position without a blade_diameter")
        if self.blade_diameter is not None:
            if self.kind not in ("bit", "stabilizer"):
                raise CaseError("blade_diameter", self.blade_diameter,
                                f"no blade on a {self.kind!r} (only on 'bit' or 'stabilizer')")
            if self.blade_diameter < self.outer_diameter:
                raise CaseError("blade_diameter", self.blade_diameter,
                                f">= outer_diameter = {self.outer_diameter:.6g} m")
            if self.blade_position is not None and self.blade_position > self.length:
                raise CaseError("blade_position", self.blade_position, f"<= length = {self.length:.6g} m")
            off = self.blade_offset
            if 0.0 < off < MIN_PIECE or 0.0 < self.length - off < MIN_PIECE:
                raise CaseError("blade_position", off, f"0, {self.length:.6g} m (an end) or at least "
                                f"{MIN_PIECE * 1e3:g} mm from both ends (the shortest piece of string)")
        return self

    @property
    def label(self) -> str:
        return self.name or self.kind

    @property
    def joint_length(self) -> float:
        """Length of one joint (body + tool joint) [m]."""
        return self.length + (self.tool_joint.length if self.tool_joint else 0.0)

    @property
    def total_length(self) -> float:
        return self.count * self.joint_length

    @property
    def blade_offset(self) -> float | None:
        """Distance of the blade node from the lower end of the body [m] (None: no blade)."""
        if self.blade_diameter is None:
            return None
        if self.blade_position is not None:
            return self.blade_position
        return 0.5 * self.length if self.kind == "stabilizer" else 0.0

    @property
    def max_outer_diameter(self) -> float:
        return max(self.outer_diameter, self.blade_diameter or 0.0,
                   self.tool_joint.outer_diameter if self.tool_joint else 0.0)


# --------------------------------------------------------------------------- physics
class Material(_Model):
    # the range of structural materials: foams to tungsten, polymers to diamond
    rho: Annotated[float, _si("density"), Field(ge=100.0, le=3.0e4)]
    E: Annotated[float, _si("modulus"), Field(ge=1.0e8, le=2.0e12)]
    nu: Annotated[float, _si("dimensionless"), Field(gt=-1.0, lt=0.5)]


class Fluid(_Model):
    density: Annotated[float, _si("density"), Field(ge=0, le=5000.0)]  # heaviest muds ~2.6 sg
    kinematic_viscosity: Annotated[float, _si("kinematic_viscosity"), Field(ge=0, le=1.0)] = 0.0
    friction_coefficient: Annotated[float, _si("dimensionless"), Field(ge=0, le=1.0)] = 0.0
    inside: bool = True
    annulus: bool = True


def _stops(v: Any) -> Any:
    if v == "all":
        return v
    if isinstance(v, str) or not isinstance(v, (list, tuple)):
        raise CaseError("", v, "\"all\" or a list of MDs")
    return tuple(to_si_array(v, "length"))


class Contact(_Model):
    # ranges: the solver's stop-stiffness continuation starts near 1e2 N/m and the regularisation
    # lengths 1/lambda stay between a picometre and a metre
    k_c: Annotated[float, _si("stiffness"), Field(ge=1.0e3, le=1.0e13)] = 1.0e9
    lambda_k: Annotated[float, _si("inverse_length"), Field(ge=1.0, le=1.0e12)] = 7.0e9
    c_c: Annotated[float, _si("damping"), Field(ge=0, le=1.0e10)] = 1.0e5
    lambda_c: Annotated[float, _si("inverse_length"), Field(ge=1.0, le=1.0e12)] = 7.0e9
    mu_s: Friction = 0.2
    mu_d: Friction | None = None  # default 0.75 mu_s
    v_r: Annotated[float, _si("velocity"), Field(ge=1.0e-6, le=10.0)] = 0.01
    stops: Annotated[Literal["all"] | tuple[float, ...], BeforeValidator(_stops)] = "all"

    @model_validator(mode="wrap")
    @classmethod
    def _defaults(cls, data: Any, handler: Any) -> "Contact":
        m = handler(data)
        if m.mu_d is None and isinstance(data, dict):
            m = handler({**data, "mu_d": 0.75 * m.mu_s})
        return m

    @model_validator(mode="after")
    def _check(self) -> "Contact":
        if self.mu_d is not None and self.mu_d > self.mu_s:
            raise CaseError("mu_d", self.mu_d, f"<= mu_s = {self.mu_s:.6g} (dynamic below static)")
        return self


class Damping(_Model):
    c_M: Annotated[float, _si("inverse_time"), Field(ge=0, le=1.0e3)] = 0.0
    c_K: Annotated[float, _si("time"), Field(ge=0, le=1.0)] = 0.0


def _rpm(v: Any) -> Any:
    if isinstance(v, str) and any(c.isalpha() for c in v):
        return to_si(v, "angular_velocity") / RAD_PER_S_PER_RPM
    return to_si(v, "dimensionless")


class Loads(_Model):
    # ranges: 10 g; 1e7 N (1000 t, ten times the largest rig's hook load); 1e6 N m; 1e4 rpm
    gravity: Annotated[float, _si("acceleration"), Field(ge=0, le=100.0)] = 9.81
    wob: Annotated[float, _si("weight"), Field(ge=0, le=1.0e7)] = 0.0  # a force, or a mass x standard gravity
    tob: Annotated[float, _si("torque"), Field(ge=0, le=1.0e6)] = 0.0
    rpm: Annotated[float, BeforeValidator(_rpm), Field(ge=-1.0e4, le=1.0e4)] = 0.0  # rev/min (the key names the unit)
    # torque and drag (drillstring tnd): magnitudes; the operation gives the direction
    trip_speed: Annotated[float, _si("velocity"), Field(gt=0)] = 0.3  # [m/s] tripping in and out
    trip_rpm: Annotated[float, BeforeValidator(_rpm), Field(ge=0)] = 0.0  # rev/min while tripping
    rop: Annotated[float, _si("velocity"), Field(gt=0)] = 10.0 / 3600.0  # [m/s] on bottom (drill, slide)

    @property
    def Omega(self) -> float:
        """Quasi-static rotary speed [rad/s], positive clockwise seen from the surface."""
        return self.rpm * RAD_PER_S_PER_RPM


class Boundary(_Model):
    top: tuple[DofName, ...] = DOF
    bottom: tuple[DofName, ...] = ()

    @model_validator(mode="after")
    def _check(self) -> "Boundary":
        for end in ("top", "bottom"):
            names = getattr(self, end)
            if len(set(names)) != len(names):
                raise CaseError(end, list(names), "each dof name at most once")
        return self


def _unit_of(dimension: str) -> BeforeValidator:
    def check(v: Any) -> Any:
        if not isinstance(v, str):
            raise CaseError("", v, f"a unit of {dimension} as a string, e.g. 'kN' or 'klbf'")
        try:
            to_si(f"1 {v}", dimension)
        except CaseError as err:
            raise CaseError("", v, f"a unit of {dimension} ({err.expected.partition('; ')[2] or err.expected})") from None
        return v
    return BeforeValidator(check)


class Display(_Model):
    """Units of the plots (outputs stay SI): ``force`` (e.g. "kN", "klbf"), ``torque``
    (e.g. "kN*m", "kft.lbf")."""

    force: Annotated[str, _unit_of("force")] = "kN"
    torque: Annotated[str, _unit_of("torque")] = "kN*m"


class MeshControls(_Model):
    max_element_length: PieceLength = 1.0


class StaticOptions(_Model):
    """Readings of the static model (docs/case-format.md ``[static]``, docs/outputs.md).

    ``torque``: ``"bend"`` (default) the nodal rotations are carried through each bend by
    parallel transport, so the twist and the torque follow the bend; ``"paper"`` they are global
    vectors (the paper's FE reading: the torque partly turns into bending at a bend).
    ``stiffening``: the axial force of the state stiffens (tension) or softens (compression)
    the string laterally (``K_GF`` in the static equations); false gives the paper's eq. 5.
    """

    torque: Literal["bend", "paper"] = "bend"
    stiffening: bool = True


# --------------------------------------------------------------------------- case
class Case(_Model):
    """A validated case, all values SI (``loads.rpm`` in rev/min, ``loads.Omega`` in rad/s)."""

    name: str
    description: str = ""
    well: Well
    string: tuple[Component, ...] = Field(min_length=1)
    material: Material
    fluid: Fluid | None = None
    contact: Contact = Contact()
    damping: Damping = Damping()
    loads: Loads = Loads()
    boundary: Boundary = Boundary()
    mesh: MeshControls = MeshControls()
    static: StaticOptions = StaticOptions()
    display: Display = Display()

    @model_validator(mode="wrap")
    @classmethod
    def _section_friction(cls, data: Any, handler: Any) -> "Case":
        m = handler(data)
        if not isinstance(data, dict) or all(s.mu_s is not None and s.mu_d is not None for s in m.well.sections):
            return m
        ratio = m.contact.mu_d / m.contact.mu_s if m.contact.mu_s > 0 else 0.0
        sections = []
        for raw, sec in zip(data["well"]["sections"], m.well.sections):
            mu_s = sec.mu_s if sec.mu_s is not None else m.contact.mu_s
            mu_d = sec.mu_d if sec.mu_d is not None else (
                m.contact.mu_d if sec.mu_s is None else ratio * mu_s)
            sections.append({**raw, "mu_s": mu_s, "mu_d": mu_d})
        return handler({**data, "well": {**data["well"], "sections": sections}})

    @model_validator(mode="after")
    def _check(self) -> "Case":
        L = self.string_length
        tol = LENGTH_RTOL * max(L, 1.0)
        if L > self.well.survey.md[-1] + tol:
            raise CaseError("string", Text(f"total length {L:.6g} m"),
                            f"<= well depth {self.well.survey.md[-1]:.6g} m (last well.survey MD)")
        if L > self.well.sections[-1].bottom_md + tol:
            raise CaseError("string", Text(f"total length {L:.6g} m"),
                            f"<= well depth {self.well.sections[-1].bottom_md:.6g} m (last well.sections bottom_md)")
        n_el = self.element_count_bound
        if n_el > MAX_ELEMENTS:
            raise CaseError("mesh.max_element_length", self.mesh.max_element_length,
                            f"a mesh of at most {MAX_ELEMENTS} elements; this string of {L:.6g} m "
                            f"would have about {n_el:.3g} (string[k].max_element_length may refine parts)")
        spans = component_spans(self)
        tops = (0.0,) + tuple(s.bottom_md for s in self.well.sections[:-1])
        for i, (comp, (a, b)) in enumerate(zip(self.string, spans)):
            parts = [("outer_diameter", comp.outer_diameter), ("blade_diameter", comp.blade_diameter),
                     ("tool_joint.outer_diameter", comp.tool_joint.outer_diameter if comp.tool_joint else None)]
            for k, sec in enumerate(self.well.sections):
                if not (a < sec.bottom_md and b > tops[k]):
                    continue
                for key, d in parts:
                    gauge = key == "blade_diameter"  # a full-gauge blade (= hole) touches the wall: j0 = 0
                    if d is not None and (d > sec.inner_diameter if gauge else d >= sec.inner_diameter):
                        where = f"well.sections[{k}]" + (f" {sec.name!r}" if sec.name else "")
                        raise CaseError(f"string[{i}].{key}", d,
                                        f"{'<=' if gauge else '<'} {sec.inner_diameter:.6g} m, the inner_diameter of "
                                        f"{where} (MD {tops[k]:.6g}-{sec.bottom_md:.6g} m) where the component sits")
        held = set(self.boundary.top) | set(self.boundary.bottom)
        for dof, motion in (("w", "axial"), ("theta_z", "torsional")):
            if dof not in held:
                raise CaseError("boundary", Text(f"top {list(self.boundary.top)}, bottom {list(self.boundary.bottom)}"),
                                f"{dof!r} held at the top or the bottom (nothing else holds the {motion} rigid "
                                f"motion of the string: its stiffness matrix is singular)")
        if self.contact.stops != "all":
            for k, s in enumerate(self.contact.stops):
                if not (-tol <= s <= L + tol):
                    raise CaseError(f"contact.stops[{k}]", s, f"an MD on the string, in [0, {L:.6g}] m")
        return self

    @property
    def element_count_bound(self) -> float:
        """Upper bound of the number of elements of the mesh (``model.mesh.build_mesh``) [-]."""
        n = 0.0
        for c in self.string:
            h = c.max_element_length or self.mesh.max_element_length
            per_joint = math.ceil(min(c.length / h, 1e300)) + (1 if c.blade_diameter is not None else 0)
            if c.tool_joint is not None:
                per_joint += math.ceil(min(c.tool_joint.length / h, 1e300))
            n += c.count * float(per_joint)
        return n

    @property
    def string_length(self) -> float:
        """Total string length [m] = bit MD (the string top is at MD 0)."""
        return float(sum(c.total_length for c in self.string))



def component_spans(case: Case) -> list[tuple[float, float]]:
    """(top MD, bottom MD) [m] of each component of ``case.string`` (bit first)."""
    bottom, spans = case.string_length, []
    for comp in case.string:
        spans.append((bottom - comp.total_length, bottom))
        bottom -= comp.total_length
    return spans
