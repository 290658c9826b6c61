"""The frame table: ArduPilot's frames by FRAME_CLASS and FRAME_TYPE, where each rotor sits and
which way it turns.

Azimuths are clockwise from the nose seen from above (rad), the angle ArduPilot's
``AP_MotorsMatrix`` gives in degrees (positive to the right). ``spin`` +1 is a CCW rotor, which
pushes the body clockwise seen from above (+yaw in FRD), -1 a CW one. ArduPilot's yaw factors
(``AP_MOTORS_MATRIX_YAW_FACTOR_CCW`` = +1, ``_CW`` = -1, the propeller's rotation seen from
above; a +1 motor speeds up for a yaw to the right) are the same numbers: spin = yaw factor.

Each frame lists its motors in output order: ``motors[i]`` is motor ``i + 1``. Every frame but
the default is ArduPilot's (``setup_quad_matrix``, ``setup_hexa_matrix``, ``setup_octa_matrix``):
its motor numbers, angles and yaw factors. The default, HEXA/PLUS (2, 0), is the paper's
hexacopter, whose moment equations fix its numbering and spins (docs/model.md): ArduPilot's
HEXA/PLUS has the same six azimuths, other numbers (1 at the nose, then 2 at 180, 3 at 240,
4 at 60, 5 at 300, 6 at 120 deg) and every spin reversed. The rotor count of a frame is
``len(frame.motors)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

CCW, CW = +1, -1


@dataclass(frozen=True, slots=True)
class Motor:
    """One rotor: its number, azimuth from the nose clockwise seen from above (rad), spin."""

    number: int
    azimuth_rad: float
    spin: int

    def position_frd_m(self, arm_m: float) -> tuple[float, float]:
        """(x, y) of the rotor hub in the body frame, m."""
        return (arm_m * math.cos(self.azimuth_rad), arm_m * math.sin(self.azimuth_rad))


@dataclass(frozen=True, slots=True)
class Frame:
    """One frame: ArduPilot's FRAME_CLASS and FRAME_TYPE numbers and names, and its motors."""

    frame_class: int
    frame_type: int
    class_name: str          # as ArduPilot prints it: "QUAD", "HEXA", "OCTA"
    type_name: str           # "PLUS", "X"
    motors: tuple[Motor, ...]

    @property
    def name(self) -> str:
        """The name as ArduPilot's banner prints it ("Frame: HEXA/PLUS"): "CLASS/TYPE"."""
        return f"{self.class_name}/{self.type_name}"


def _motors(*rows: tuple[float, int]) -> tuple[Motor, ...]:
    """Motors 1, 2, ... from (azimuth deg, spin) rows in output order."""
    return tuple(Motor(n, math.radians(az), spin) for n, (az, spin) in enumerate(rows, 1))


#: The paper's "plus" hexacopter (moment equations read in FRD, motor 1 at the nose).
HEXA_PLUS: tuple[Motor, ...] = _motors(
    (0.0, CCW), (180.0, CW), (300.0, CW), (120.0, CCW), (60.0, CW), (240.0, CCW))

#: (FRAME_CLASS, FRAME_TYPE) -> Frame
FRAMES: dict[tuple[int, int], Frame] = {(f.frame_class, f.frame_type): f for f in (
    Frame(1, 0, "QUAD", "PLUS", _motors((90.0, CCW), (-90.0, CCW), (0.0, CW), (180.0, CW))),
    Frame(1, 1, "QUAD", "X", _motors((45.0, CCW), (-135.0, CCW), (-45.0, CW), (135.0, CW))),
    Frame(2, 0, "HEXA", "PLUS", HEXA_PLUS),
    Frame(2, 1, "HEXA", "X", _motors((90.0, CW), (-90.0, CCW), (-30.0, CW), (150.0, CCW),
                                     (30.0, CCW), (-150.0, CW))),
    Frame(3, 0, "OCTA", "PLUS", _motors((0.0, CW), (180.0, CW), (45.0, CCW), (135.0, CCW),
                                        (-45.0, CCW), (-135.0, CCW), (-90.0, CW), (90.0, CW))),
    Frame(3, 1, "OCTA", "X", _motors((22.5, CW), (-157.5, CW), (67.5, CCW), (157.5, CCW),
                                     (-22.5, CCW), (-112.5, CCW), (-67.5, CW), (112.5, CW))),
)}

DEFAULT_FRAME = (2, 0)
#: the most rotors any frame of the table has
MAX_ROTORS = max(len(f.motors) for f in FRAMES.values())


def frame(frame_class: int, frame_type: int) -> Frame:
    """The table's frame (KeyError if it has none of that class and type)."""
    return FRAMES[(frame_class, frame_type)]


def frame_motors(frame_class: int, frame_type: int) -> tuple[Motor, ...]:
    """The motors of a frame, in output order."""
    return frame(frame_class, frame_type).motors


def frame_name(frame_class: int, frame_type: int) -> str:
    """ArduPilot's name of a frame, "CLASS/TYPE" ("HEXA/PLUS")."""
    return frame(frame_class, frame_type).name


def supported_frames() -> str:
    """The table for a message: "1/0 QUAD/PLUS, 1/1 QUAD/X, ..."."""
    return ", ".join(f"{c}/{t} {f.name}" for (c, t), f in sorted(FRAMES.items()))
