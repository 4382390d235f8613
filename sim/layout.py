"""Where things stand in the rooms: the one place that fixes the scene's geometry.

World frame: x east, y north, z up, metres; the floor is z = 0. ``models/rooms.xml`` is built to
these numbers (a test checks it), the motion script plans the walk with them, and the magnetic
environment of the simulated BNO055 places its iron here.

Plan (top view)::

      y
      ^      bedroom  x in [-1.6, 2.6], y in [-2.4, 1.2]
      |   +---------------------------+
      |   |  [====== bed ======]      |
      |   |   (person gets up here,   |
      |   |    sits on the south edge)|
      |   |                 radiator  |
      |   +-----------+door+----------+  y = -2.4 (door x in [1.3, 2.1])
      |               |  washroom     |
      |               |   toilet      |  washroom x in [0.9, 2.6], y in [-4.4, -2.4]
      |               +---------------+
      +-----------------------------------> x
"""

from __future__ import annotations

from dataclasses import dataclass

# Bed: long axis along x; the person lies along it, head towards -x, and gets up on the south
# (-y) edge. Mattress top at 0.50 m (typical bed height 0.45-0.55 m).
BED_CENTER_XY: tuple[float, float] = (0.0, 0.0)
BED_SIZE_XY: tuple[float, float] = (2.0, 0.9)
MATTRESS_TOP_Z: float = 0.50

# Walls and the door between bedroom and washroom.
BEDROOM_X: tuple[float, float] = (-1.6, 2.6)
BEDROOM_Y: tuple[float, float] = (-2.4, 1.2)
WASHROOM_X: tuple[float, float] = (0.9, 2.6)
WASHROOM_Y: tuple[float, float] = (-4.4, -2.4)
DOOR_X: tuple[float, float] = (1.3, 2.1)
DOOR_WALL_Y: float = -2.4

# Toilet: seat top at 0.42 m (standard 0.40-0.43 m); its bowl centre, against the south wall,
# so that the person walks in, turns to face north (away from the cistern) and sits.
TOILET_SEAT_XY: tuple[float, float] = (1.7, -3.85)
TOILET_SEAT_Z: float = 0.42


@dataclass(frozen=True)
class IronObject:
    """A ferromagnetic object of the rooms, as the magnetic environment sees it.

    Attributes:
        name: what it is.
        position_w: (3,) m, centre of the iron in the world frame.
    """

    name: str
    position_w: tuple[float, float, float]


IRON_OBJECTS: tuple[IronObject, ...] = (
    IronObject("bed_frame", (0.0, 0.0, 0.30)),
    IronObject("radiator", (2.45, -1.6, 0.45)),
    IronObject("toilet_pipes", (1.7, -4.30, 0.25)),
)
