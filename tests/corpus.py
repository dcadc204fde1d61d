"""A parametrised corpus of wells for the static solver (tests/test_static_corpus.py, bench/).

Each well is a :class:`WellSpec`: a profile (vertical to the kickoff, a build at a constant rate
to the final inclination with an optional turn in azimuth, a hold; ``drop`` > 0 makes an S-well
that drops back by that angle at the same rate), a string (BHA of collars with a near-bit and a
string stabiliser, then drill pipe with tool joints), casing to a shoe and open hole below, and
loads. :func:`corpus` crosses three kickoff depths (a short, a 1 km and a 2 km vertical section),
three final inclinations (30, 60 and 90 deg) and three string/load variants: 27 wells from 1.8 to
4.6 km MD. :func:`case_dict` turns a spec into a case dictionary at any mesh density
(``coarse=True``: 2 elements per pipe joint, for CI; False: the production density of
paper-3d, 1.3 m in the pipe, 0.65 m in the BHA).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

#: (outer, inner, tool-joint outer, tool-joint inner) diameters [m] and weights of the variants
PIPES = {
    "5in": (0.127, 0.108, 0.162, 0.095),
    "4in": (0.1016, 0.0849, 0.127, 0.065),
}


@dataclass(frozen=True)
class WellSpec:
    """One corpus well (SI units, angles in degrees)."""

    name: str
    kickoff: float  # MD of the end of the vertical section [m]
    inc: float  # final inclination [deg]
    build: float  # build (and drop) rate [deg/30 m]
    turn: float  # azimuth change over the build [deg]
    drop: float  # S-well: inclination dropped after the hold [deg] (0: none)
    hold: float  # hold length after the build [m]
    pipe: str  # key of PIPES
    hole: float  # open-hole diameter [m]
    casing: float  # casing inner diameter [m]
    wob: float  # [N]
    tob: float  # [N m]
    rpm: float  # [rev/min]
    mud: float  # mud density [kg/m^3], 0: dry

    @property
    def stations(self) -> tuple[list[float], list[float], list[float]]:
        """Survey stations (md [m], inc [deg], azi [deg])."""
        b_len = self.inc / self.build * 30.0
        md = [0.0, self.kickoff, self.kickoff + b_len, self.kickoff + b_len + self.hold]
        inc = [0.0, 0.0, self.inc, self.inc]
        azi = [0.0, 0.0, self.turn, self.turn]
        if self.drop > 0:
            md.append(md[-1] + self.drop / self.build * 30.0)
            inc.append(self.inc - self.drop)
            azi.append(self.turn)
            md.append(md[-1] + 300.0)
            inc.append(self.inc - self.drop)
            azi.append(self.turn)
        return md, inc, azi

    @property
    def md(self) -> float:
        return self.stations[0][-1]


VARIANTS = (
    dict(build=3.0, turn=0.0, drop=0.0, pipe="5in", hole=0.216, casing=0.222, wob=40e3, tob=3e3, rpm=120.0, mud=1200.0),
    dict(build=2.0, turn=45.0, drop=0.0, pipe="5in", hole=0.216, casing=0.222, wob=60e3, tob=5e3, rpm=80.0, mud=1500.0),
    dict(build=4.0, turn=-30.0, drop=20.0, pipe="4in", hole=0.1556, casing=0.1594, wob=20e3, tob=2e3, rpm=150.0,
         mud=0.0),
)


def corpus() -> list[WellSpec]:
    """The 27 corpus wells (module docstring)."""
    out = []
    for kickoff, inc, (k, var) in itertools.product((300.0, 1000.0, 2000.0), (30.0, 60.0, 90.0), enumerate(VARIANTS)):
        drop = min(var["drop"], inc - 10.0)
        spec = {**var, "drop": drop}
        out.append(WellSpec(name=f"k{kickoff:.0f}-i{inc:.0f}-v{k}", kickoff=kickoff, inc=inc, hold=800.0, **spec))
    return out


def case_dict(spec: WellSpec, coarse: bool = True) -> dict:
    """Case dictionary of ``spec`` (``model.case_load.case_from_dict``); see the module docstring."""
    od, idd, tj_od, tj_id = PIPES[spec.pipe]
    collar_od = min(0.159, spec.hole - 0.05)
    blade = spec.hole - 0.002
    md, inc, azi = spec.stations
    shoe = round(0.5 * spec.md, 1)
    h_bha = 5.0 if coarse else 0.65
    bha = [
        {"kind": "bit", "length": 0.5, "outer_diameter": collar_od, "inner_diameter": 0.071, "blade_diameter": blade,
         "max_element_length": h_bha},
        {"kind": "stabilizer", "length": 5.0, "outer_diameter": collar_od, "inner_diameter": 0.071,
         "blade_diameter": blade, "max_element_length": h_bha},
        {"kind": "collar", "length": 9.1, "outer_diameter": collar_od, "inner_diameter": 0.071, "max_element_length": h_bha},
        {"kind": "stabilizer", "length": 5.0, "outer_diameter": collar_od, "inner_diameter": 0.071,
         "blade_diameter": blade, "max_element_length": h_bha},
        {"kind": "collar", "length": 9.1, "outer_diameter": collar_od, "inner_diameter": 0.071, "count": 8,
         "max_element_length": h_bha},
    ]
    bha_len = 0.5 + 5.0 + 9.1 + 5.0 + 8 * 9.1
    joint = 9.2
    n = int((spec.md - bha_len - 1.0) // joint)
    pup = spec.md - bha_len - n * joint
    string = bha + [
        {"kind": "pipe", "length": joint - 0.3, "outer_diameter": od, "inner_diameter": idd, "count": n,
         "tool_joint": {"length": 0.3, "outer_diameter": tj_od, "inner_diameter": tj_id}},
        {"kind": "pipe", "name": "pup joint", "length": pup, "outer_diameter": od, "inner_diameter": idd},
    ]
    d = {
        "name": spec.name,
        "well": {
            "survey": {"md": md, "inc": inc, "azi": azi, "angle_unit": "deg"},
            "sections": [
                {"kind": "casing", "name": "casing", "bottom_md": shoe, "inner_diameter": spec.casing, "mu_s": 0.2},
                {"kind": "open_hole", "name": "open hole", "bottom_md": spec.md, "inner_diameter": spec.hole, "mu_s": 0.3},
            ],
        },
        "string": string,
        "material": {"rho": 7860.0, "E": 2.1e11, "nu": 0.3},
        "contact": {"k_c": 1e9, "lambda_k": 7e9},
        "loads": {"gravity": 9.81, "wob": spec.wob, "tob": spec.tob, "rpm": spec.rpm},
        "boundary": {"top": ["u", "v", "w", "theta_x", "theta_y", "theta_z"], "bottom": []},
        "mesh": {"max_element_length": 4.5 if coarse else 1.3},
    }
    if spec.mud > 0:
        d["fluid"] = {"density": spec.mud, "kinematic_viscosity": 1e-6, "friction_coefficient": 0.013}
    return d
