"""Furniture built from primitives: one builder per category.

Each builder draws one object in its local frame - x across its width, y from back (-depth/2,
the side against a wall) to front (+depth/2), z up from the floor - from fractions of the
object's declared size, so every part stays inside the declared box (footprint x height): the
validator's overlap test and the simulator's collisions then agree. `color` paints the parts
named by the category's `color_role`; the rest use the fixed colours below.
"""

from __future__ import annotations

import math
from typing import Callable

from .primitive import Part, rgb01
from .schema import ObjectInstance

Color = tuple[float, float, float]

WOOD: Color = (0.42, 0.28, 0.16)
DARK_WOOD: Color = (0.25, 0.16, 0.09)
METAL: Color = (0.62, 0.63, 0.66)
CHROME: Color = (0.82, 0.83, 0.86)
BLACK: Color = (0.06, 0.06, 0.07)
SCREEN: Color = (0.04, 0.06, 0.11)
WHITE: Color = (0.95, 0.95, 0.94)
LINEN: Color = (0.93, 0.92, 0.88)
STONE: Color = (0.78, 0.76, 0.72)
SOIL: Color = (0.22, 0.15, 0.09)
GLASS: Color = (0.72, 0.84, 0.9)
LEAF: tuple[Color, ...] = ((0.16, 0.45, 0.18), (0.22, 0.55, 0.2), (0.12, 0.38, 0.15))
BOOKS: tuple[Color, ...] = (
    (0.6, 0.15, 0.12), (0.15, 0.3, 0.55), (0.85, 0.7, 0.25), (0.2, 0.45, 0.3), (0.9, 0.9, 0.85), (0.35, 0.2, 0.4)
)


def shade(color: Color, factor: float) -> Color:
    return tuple(min(1.0, max(0.0, c * factor)) for c in color)  # type: ignore[return-value]


MIN_PART_SIDE_M = 0.001  # a part thinner than this is not drawn (the bundled scenes' thinnest: 5 mm)


class _Drawing:
    """Collects parts in an object's local frame and places them in the world."""

    def __init__(self, obj: ObjectInstance):
        self.obj = obj
        self.w, self.d, self.h = obj.size
        self.yaw = math.radians(obj.yaw_deg)
        self.main = rgb01(obj.color)
        self.parts: list[Part] = []

    def _add(self, shape: str, size, x: float, y: float, z: float, color: Color) -> None:
        if min(size) < MIN_PART_SIDE_M:
            # The builders' fixed measures (a tap 4 cm above the counter) leave nothing of some
            # parts on a very small object; pybullet refuses a shape without extent.
            return
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        wx = self.obj.position[0] + c * x - s * y
        wy = self.obj.position[1] + s * x + c * y
        self.parts.append(
            Part(shape=shape, size=tuple(float(v) for v in size), position=(wx, wy, z), yaw=self.yaw,  # type: ignore[arg-type]
                 color=tuple(float(v) for v in color), owner=self.obj.id, category=self.obj.category)  # type: ignore[arg-type]
        )

    def box(self, x0: float, x1: float, y0: float, y1: float, z0: float, z1: float, color: Color) -> None:
        """An axis-aligned (in the local frame) box spanning [x0, x1] x [y0, y1] x [z0, z1]."""
        self._add("box", (x1 - x0, y1 - y0, z1 - z0), (x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2, color)

    def cylinder(self, x: float, y: float, diameter: float, z0: float, z1: float, color: Color) -> None:
        self._add("cylinder", (diameter, diameter, z1 - z0), x, y, (z0 + z1) / 2, color)

    def sphere(self, x: float, y: float, z: float, diameter: float, color: Color) -> None:
        self._add("sphere", (diameter, diameter, diameter), x, y, z, color)

    def legs(self, z1: float, thickness: float, inset: float, color: Color, round_: bool = False) -> None:
        """Four legs at the corners of the footprint, from the floor to z1."""
        hw, hd = self.w / 2 - inset, self.d / 2 - inset
        for sx in (-1, 1):
            for sy in (-1, 1):
                cx, cy = sx * (hw - thickness / 2), sy * (hd - thickness / 2)
                if round_:
                    self.cylinder(cx, cy, thickness, 0.0, z1, color)
                else:
                    self.box(cx - thickness / 2, cx + thickness / 2, cy - thickness / 2, cy + thickness / 2, 0.0, z1, color)


# --- seating ---------------------------------------------------------------------------------


def sofa(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    arm = min(0.22, 0.12 * w)
    back = min(0.25, 0.28 * d)
    leg = min(0.08, 0.1 * h)
    seat_top = 0.5 * h
    f.legs(leg, 0.05, 0.04, DARK_WOOD)
    f.box(-w / 2 + arm, w / 2 - arm, -d / 2, d / 2, leg, seat_top - 0.08 * h, f.main)  # base
    f.box(-w / 2, w / 2, -d / 2, -d / 2 + back, leg, h, f.main)  # back
    for side in (-1, 1):  # arms
        x_outer = side * w / 2
        f.box(min(x_outer, x_outer - side * arm), max(x_outer, x_outer - side * arm), -d / 2, d / 2, leg, 0.72 * h, shade(f.main, 0.9))
    seats = max(1, min(3, round((w - 2 * arm) / 0.6)))
    inner = w - 2 * arm
    for k in range(seats):  # seat cushions with a small gap between them
        x0 = -w / 2 + arm + k * inner / seats
        f.box(x0 + 0.01, x0 + inner / seats - 0.01, -d / 2 + back, d / 2 - 0.02, seat_top - 0.08 * h, seat_top, shade(f.main, 1.12))
        f.box(x0 + 0.02, x0 + inner / seats - 0.02, -d / 2 + back, -d / 2 + back + 0.15 * d, seat_top, 0.88 * h, shade(f.main, 1.06))


def armchair(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    arm = min(0.2, 0.2 * w)
    back = min(0.22, 0.25 * d)
    leg = min(0.1, 0.12 * h)
    seat_top = 0.5 * h
    f.legs(leg, 0.05, 0.05, DARK_WOOD, round_=True)
    f.box(-w / 2 + arm, w / 2 - arm, -d / 2 + back, d / 2, leg, seat_top, shade(f.main, 1.1))
    f.box(-w / 2, w / 2, -d / 2, -d / 2 + back, leg, h, f.main)
    f.box(-w / 2, -w / 2 + arm, -d / 2, d / 2, leg, 0.7 * h, shade(f.main, 0.9))
    f.box(w / 2 - arm, w / 2, -d / 2, d / 2, leg, 0.7 * h, shade(f.main, 0.9))


def chair(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    seat_z = 0.5 * h
    leg = min(0.045, 0.1 * w)
    f.legs(seat_z - 0.04, leg, 0.02, shade(f.main, 0.55))
    f.box(-w / 2 + 0.01, w / 2 - 0.01, -d / 2 + 0.01, d / 2 - 0.01, seat_z - 0.04, seat_z, f.main)  # seat
    f.box(-w / 2 + 0.02, w / 2 - 0.02, -d / 2 + 0.02, -d / 2 + 0.02 + leg, seat_z, h, f.main)  # back
    f.box(-w / 2 + 0.02, w / 2 - 0.02, -d / 2 + 0.02, -d / 2 + 0.02 + leg, h - 0.03, h, shade(f.main, 0.8))


# --- beds and storage ------------------------------------------------------------------------


def bed(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    head = min(0.08, 0.05 * d)
    frame_top = min(0.32, 0.32 * h)
    mattress_top = min(0.55, 0.55 * h)
    f.legs(0.08, 0.06, 0.0, DARK_WOOD)
    f.box(-w / 2, w / 2, -d / 2 + head, d / 2, 0.08, frame_top, WOOD)  # frame
    f.box(-w / 2 + 0.04, w / 2 - 0.04, -d / 2 + head + 0.02, d / 2 - 0.04, frame_top, mattress_top, LINEN)
    blanket_start = -d / 2 + head + 0.5
    f.box(-w / 2 + 0.02, w / 2 - 0.02, blanket_start, d / 2 - 0.02, mattress_top - 0.12, mattress_top + 0.03, f.main)
    pillows = 2 if w > 1.1 else 1
    span = (w - 0.16) / pillows
    for k in range(pillows):
        x0 = -w / 2 + 0.08 + k * span
        f.box(x0 + 0.03, x0 + span - 0.03, -d / 2 + head + 0.06, -d / 2 + head + 0.42, mattress_top, mattress_top + 0.12, WHITE)
    f.box(-w / 2, w / 2, -d / 2, -d / 2 + head, 0.0, h, WOOD)  # headboard
    f.box(-w / 2, w / 2, -d / 2, -d / 2 + head, h - 0.06, h, DARK_WOOD)


def wardrobe(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    f.box(-w / 2 + 0.02, w / 2 - 0.02, -d / 2, d / 2 - 0.06, 0.0, 0.08, DARK_WOOD)  # plinth
    f.box(-w / 2, w / 2, -d / 2, d / 2 - 0.02, 0.08, h, f.main)
    doors = 2 if w > 0.7 else 1
    for k in range(doors):
        x0 = -w / 2 + k * w / doors
        f.box(x0 + 0.01, x0 + w / doors - 0.01, d / 2 - 0.02, d / 2, 0.1, h - 0.02, shade(f.main, 1.06))
        handle_x = x0 + w / doors - 0.07 if k == 0 and doors == 2 else x0 + 0.04
        f.box(handle_x, handle_x + 0.03, d / 2 - 0.02, d / 2, 0.4 * h, 0.6 * h, DARK_WOOD)


def dresser(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    f.legs(0.08, 0.05, 0.02, DARK_WOOD)
    f.box(-w / 2, w / 2, -d / 2, d / 2 - 0.02, 0.08, h - 0.03, f.main)
    f.box(-w / 2, w / 2, -d / 2, d / 2, h - 0.03, h, WOOD)  # top
    rows = 3
    span = (h - 0.14) / rows
    for k in range(rows):
        z0 = 0.09 + k * span
        f.box(-w / 2 + 0.03, w / 2 - 0.03, d / 2 - 0.02, d / 2, z0 + 0.01, z0 + span - 0.01, shade(f.main, 1.05))
        for x in (-w / 4, w / 4):
            f.box(x - 0.06, x + 0.06, d / 2 - 0.02, d / 2, z0 + span / 2 - 0.01, z0 + span / 2 + 0.01, CHROME)


def nightstand(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    f.legs(0.07, 0.04, 0.02, DARK_WOOD)
    f.box(-w / 2, w / 2, -d / 2, d / 2 - 0.02, 0.07, h - 0.03, f.main)
    f.box(-w / 2, w / 2, -d / 2, d / 2, h - 0.03, h, shade(f.main, 0.8))
    f.box(-w / 2 + 0.03, w / 2 - 0.03, d / 2 - 0.02, d / 2, 0.55 * h, 0.9 * h, shade(f.main, 1.1))
    f.box(-0.04, 0.04, d / 2 - 0.02, d / 2, 0.71 * h, 0.74 * h, CHROME)


def bookshelf(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    side = 0.03
    f.box(-w / 2, w / 2, -d / 2, -d / 2 + 0.02, 0.0, h, shade(f.main, 0.85))  # back panel
    f.box(-w / 2, -w / 2 + side, -d / 2, d / 2, 0.0, h, f.main)
    f.box(w / 2 - side, w / 2, -d / 2, d / 2, 0.0, h, f.main)
    shelves = max(2, int(h / 0.38))
    gap = (h - side) / shelves
    for k in range(shelves + 1):
        z = k * gap
        f.box(-w / 2 + side, w / 2 - side, -d / 2, d / 2, z, z + side, f.main)
    for k in range(shelves):  # a row of books on every shelf, in a fixed pattern of colours
        z0 = k * gap + side
        x = -w / 2 + side + 0.01
        n = 0
        while x < w / 2 - side - 0.06 and n < 40:
            thick = 0.05 + 0.02 * ((k + n) % 3)
            if x + thick > w / 2 - side - 0.01:
                break
            if (k * 7 + n) % 9 != 8:  # leave a few gaps so the rows read as books
                height = min(gap - side - 0.02, (0.6 + 0.1 * ((n * 5 + k) % 4)) * (gap - side))
                f.box(x, x + thick, -d / 2 + 0.03, d / 2 - 0.03, z0, z0 + height, BOOKS[(n + 2 * k) % len(BOOKS)])
            x += thick + 0.004
            n += 1


# --- tables and desks ------------------------------------------------------------------------


def table(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    top = min(0.045, 0.08 * h)
    f.box(-w / 2, w / 2, -d / 2, d / 2, h - top, h, f.main)
    f.legs(h - top, min(0.07, 0.08 * min(w, d)), 0.06, shade(f.main, 0.7))


def coffee_table(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    top = min(0.05, 0.12 * h)
    f.box(-w / 2, w / 2, -d / 2, d / 2, h - top, h, f.main)
    f.legs(h - top, 0.05, 0.04, shade(f.main, 0.7))
    f.box(-w / 2 + 0.1, w / 2 - 0.1, -d / 2 + 0.1, d / 2 - 0.1, 0.1, 0.12, shade(f.main, 0.85))  # lower shelf


def desk(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    f.box(-w / 2, w / 2, -d / 2, d / 2, h - 0.035, h, f.main)
    f.box(-w / 2 + 0.02, -w / 2 + 0.05, -d / 2 + 0.03, d / 2 - 0.03, 0.0, h - 0.035, METAL)  # left panel
    drawers = min(0.42, 0.35 * w)
    f.box(w / 2 - drawers, w / 2 - 0.02, -d / 2 + 0.03, d / 2 - 0.02, 0.0, h - 0.035, shade(f.main, 0.9))
    for k in range(3):
        z = 0.08 + k * (h - 0.15) / 3
        f.box(w / 2 - drawers / 2 - 0.05, w / 2 - drawers / 2 + 0.05, d / 2 - 0.02, d / 2, z + 0.12, z + 0.14, CHROME)
    f.box(-w / 2 + 0.05, w / 2 - drawers, -d / 2 + 0.03, -d / 2 + 0.05, 0.35 * h, h - 0.035, METAL)  # modesty panel


# --- living room -----------------------------------------------------------------------------


def tv(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    screen_h = min(0.62 * w * 0.9, 0.6 * h)
    f.box(-0.3 * w, 0.3 * w, -d / 2, d / 2, 0.0, 0.03, f.main)  # base plate
    f.box(-0.03, 0.03, -0.04, 0.02, 0.03, h - screen_h + 0.1, f.main)  # pole
    f.box(-w / 2, w / 2, -0.03, 0.02, h - screen_h, h, f.main)  # frame
    f.box(-w / 2 + 0.03, w / 2 - 0.03, 0.02, 0.03, h - screen_h + 0.03, h - 0.03, SCREEN)  # glass


def plant(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    size = min(w, d)
    pot_h = min(0.35, 0.28 * h)
    f.cylinder(0.0, 0.0, 0.62 * size, 0.0, pot_h, f.main)
    f.cylinder(0.0, 0.0, 0.66 * size, pot_h - 0.03, pot_h, shade(f.main, 0.85))  # rim
    f.cylinder(0.0, 0.0, 0.56 * size, pot_h, pot_h + 0.01, SOIL)
    crown = min(size, h - pot_h)  # the foliage's width
    tall = h - pot_h > 1.3 * crown
    if tall:  # a stem with clumps of leaves up it
        f.cylinder(0.0, 0.0, 0.05, pot_h, h - crown / 2, DARK_WOOD)
    top = 0.75 * crown
    f.sphere(0.0, 0.0, h - top / 2, top, LEAF[0])
    clumps = 7 if tall else 5
    low = pot_h + 0.35 * (h - pot_h) if tall else pot_h + 0.25 * crown
    for k in range(clumps):  # clumps round the centre, spiralling down, each inside the footprint
        dia = ((0.72 if tall else 0.55) - 0.05 * (k % 2)) * crown
        angle = 2.4 * k  # radians: the golden angle spreads them evenly
        reach = (size - dia) / 2
        z = h - top * 0.7 - (h - top * 0.7 - low) * (k + 1) / clumps
        z = min(max(z, dia / 2), h - dia / 2)
        f.sphere(reach * math.cos(angle), reach * math.sin(angle), z, dia, LEAF[(k + 1) % len(LEAF)])


def lamp(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    size = min(w, d)
    f.cylinder(0.0, 0.0, 0.6 * size, 0.0, 0.03, BLACK)
    f.cylinder(0.0, 0.0, 0.03, 0.03, h - 0.2 * h, METAL)
    f.cylinder(0.0, 0.0, size, 0.75 * h, h, f.main)  # shade
    f.sphere(0.0, 0.0, 0.75 * h + 0.04, 0.08, (1.0, 0.95, 0.75))  # bulb glowing below the shade


# --- kitchen ---------------------------------------------------------------------------------


def counter(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    top = 0.04
    plinth = min(0.1, 0.12 * h)
    f.box(-w / 2, w / 2, -d / 2, d / 2 - 0.06, 0.0, plinth, BLACK)
    f.box(-w / 2, w / 2, -d / 2, d / 2 - 0.03, plinth, h - top, f.main)
    f.box(-w / 2, w / 2, -d / 2, d / 2, h - top, h, STONE)
    doors = max(1, round(w / 0.6))
    span = w / doors
    for k in range(doors):
        x0 = -w / 2 + k * span
        f.box(x0 + 0.005, x0 + span - 0.005, d / 2 - 0.03, d / 2 - 0.01, plinth + 0.01, h - top - 0.01, shade(f.main, 1.04))
        f.box(x0 + span / 2 - 0.1, x0 + span / 2 + 0.1, d / 2 - 0.01, d / 2, h - top - 0.08, h - top - 0.06, CHROME)


def fridge(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    f.box(-w / 2, w / 2, -d / 2, d / 2 - 0.04, 0.0, h, f.main)
    split = 0.62 * h
    f.box(-w / 2 + 0.01, w / 2 - 0.01, d / 2 - 0.04, d / 2 - 0.02, 0.02, split - 0.01, shade(f.main, 0.96))
    f.box(-w / 2 + 0.01, w / 2 - 0.01, d / 2 - 0.04, d / 2 - 0.02, split + 0.01, h - 0.02, shade(f.main, 0.96))
    handle = BLACK if sum(f.main) > 1.5 else CHROME
    f.box(w / 2 - 0.09, w / 2 - 0.06, d / 2 - 0.02, d / 2, split - 0.45, split - 0.1, handle)
    f.box(w / 2 - 0.09, w / 2 - 0.06, d / 2 - 0.02, d / 2, split + 0.08, split + 0.35, handle)


def oven(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    f.box(-w / 2, w / 2, -d / 2, d / 2 - 0.02, 0.0, h - 0.03, f.main)
    f.box(-w / 2, w / 2, -d / 2, d / 2, h - 0.03, h, BLACK)  # cooktop
    for x in (-w / 4, w / 4):
        for y in (-d / 4, d / 4):
            f.cylinder(x, y, min(0.18, 0.35 * min(w, d)), h - 0.032, h - 0.001, (0.25, 0.25, 0.27))
    f.box(-w / 2 + 0.05, w / 2 - 0.05, d / 2 - 0.02, d / 2, 0.12 * h, 0.62 * h, BLACK)  # door window
    f.box(-w / 2 + 0.06, w / 2 - 0.06, d / 2 - 0.02, d / 2, 0.68 * h, 0.71 * h, CHROME)  # handle
    f.box(-w / 2 + 0.02, w / 2 - 0.02, d / 2 - 0.02, d / 2, 0.78 * h, 0.92 * h, (0.18, 0.18, 0.2))  # controls
    for k in range(4):
        x = -w / 2 + (k + 1) * w / 5
        f.box(x - 0.02, x + 0.02, d / 2 - 0.025, d / 2, 0.83 * h, 0.87 * h, CHROME)


def sink(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    top = 0.82 * h
    f.box(-w / 2 + 0.02, w / 2 - 0.02, -d / 2, d / 2 - 0.04, 0.0, top, f.main)  # cabinet
    f.box(-w / 2 + 0.03, w / 2 - 0.03, d / 2 - 0.04, d / 2 - 0.02, 0.05, top - 0.03, shade(f.main, 0.95))
    f.box(-0.08, 0.08, d / 2 - 0.02, d / 2, top - 0.1, top - 0.08, CHROME)
    f.box(-w / 2, w / 2, -d / 2, d / 2, top, top + 0.04, STONE)  # counter
    basin = 0.7 * min(w, d)
    f.cylinder(0.0, 0.05 * d, basin, top + 0.04, top + 0.1, WHITE)
    f.cylinder(0.0, 0.05 * d, basin - 0.08, top + 0.095, top + 0.1, (0.65, 0.67, 0.7))  # inside of the bowl
    f.cylinder(0.0, -d / 2 + 0.05, 0.04, top + 0.04, h, CHROME)  # tap
    f.box(-0.015, 0.015, -d / 2 + 0.05, -d / 2 + 0.16, h - 0.03, h, CHROME)


def washing_machine(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    inset = 0.06  # the front face sits back so the round door can bulge out of it
    f.box(-w / 2, w / 2, -d / 2, d / 2 - inset, 0.0, h, f.main)
    f.box(-w / 2, w / 2, d / 2 - inset, d / 2, 0.84 * h, h, shade(f.main, 0.97))  # top panel, flush
    f.box(-w / 2 + 0.03, w / 4, d / 2 - 0.005, d / 2, 0.88 * h, 0.95 * h, (0.3, 0.3, 0.32))  # display
    f.cylinder(w / 2 - 0.08, d / 2 - 0.02, 0.04, 0.88 * h, 0.95 * h, CHROME)  # dial
    # The round door: a dark glass sphere whose cap shows through the front as a porthole.
    radius = min(0.25, 0.45 * w, d / 2)
    f.sphere(0.0, d / 2 - radius, 0.45 * h, 2 * radius, (0.12, 0.14, 0.18))
    f.box(0.2 * w, 0.2 * w + 0.03, d / 2 - inset, d / 2 - inset + 0.03, 0.4 * h, 0.5 * h, CHROME)  # handle


# --- bathroom --------------------------------------------------------------------------------


def toilet(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    tank_d = min(0.2, 0.3 * d)
    f.box(-w / 2, w / 2, -d / 2, -d / 2 + tank_d, 0.5 * h, h - 0.02, f.main)  # tank
    f.box(-w / 2 + 0.005, w / 2 - 0.005, -d / 2, -d / 2 + tank_d, h - 0.02, h, shade(f.main, 0.93))  # lid
    f.cylinder(0.0, -d / 2 + tank_d / 2, 0.04, h - 0.005, h, CHROME)  # flush button
    f.box(-0.3 * w, 0.3 * w, -d / 2 + 0.05, d / 2 - 0.25 * w, 0.0, 0.5 * h, shade(f.main, 0.97))  # pedestal
    bowl_y = d / 2 - w / 2
    f.cylinder(0.0, bowl_y, w, 0.3 * h, 0.5 * h, f.main)  # bowl
    f.cylinder(0.0, bowl_y, w - 0.02, 0.5 * h, 0.53 * h, shade(f.main, 0.9))  # seat
    f.box(-w / 2 + 0.02, w / 2 - 0.02, -d / 2 + tank_d, bowl_y, 0.3 * h, 0.5 * h, f.main)  # joins bowl and tank


def bathtub(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    wall = min(0.08, 0.12 * w)
    rim_z = 0.92 * h
    f.box(-w / 2 + wall, w / 2 - wall, -d / 2 + wall, d / 2 - wall, 0.0, 0.12, shade(f.main, 0.9))  # bottom
    f.box(-w / 2 + wall, w / 2 - wall, -d / 2 + wall, d / 2 - wall, 0.12, 0.13, (0.82, 0.86, 0.88))  # inside
    f.box(-w / 2, -w / 2 + wall, -d / 2, d / 2, 0.0, rim_z, f.main)
    f.box(w / 2 - wall, w / 2, -d / 2, d / 2, 0.0, rim_z, f.main)
    f.box(-w / 2 + wall, w / 2 - wall, -d / 2, -d / 2 + wall, 0.0, rim_z, f.main)
    f.box(-w / 2 + wall, w / 2 - wall, d / 2 - wall, d / 2, 0.0, rim_z, f.main)
    f.cylinder(0.0, -d / 2 + wall / 2, 0.04, rim_z, h, CHROME)  # tap on the rim at the back


def shower(f: _Drawing) -> None:
    w, d, h = f.w, f.d, f.h
    f.box(-w / 2, w / 2, -d / 2, d / 2, 0.0, 0.08, WHITE)  # tray
    f.cylinder(0.0, 0.0, 0.06, 0.08, 0.085, (0.4, 0.4, 0.42))  # drain
    post = 0.04
    for x in (-w / 2, w / 2 - post):
        f.box(x, x + post, d / 2 - post, d / 2, 0.08, h, f.main)  # front posts
    f.box(-w / 2, w / 2, d / 2 - post, d / 2, h - post, h, f.main)  # top rail
    f.box(w / 2 - 0.015, w / 2, -d / 2, d / 2 - post, 0.08, h - post, GLASS)  # side glass panel
    f.box(w / 2 - post, w / 2, -d / 2, -d / 2 + post, 0.08, h, f.main)
    f.box(-0.015, 0.015, -d / 2, -d / 2 + 0.03, 0.9, 0.85 * h, CHROME)  # riser along the back wall
    f.cylinder(0.0, -d / 2 + 0.12, 0.18, 0.85 * h - 0.03, 0.85 * h, CHROME)  # shower head
    f.box(-0.015, 0.015, -d / 2, -d / 2 + 0.12, 0.85 * h - 0.02, 0.85 * h, CHROME)


BUILDERS: dict[str, Callable[[_Drawing], None]] = {
    "sofa": sofa,
    "toilet": toilet,
    "tv": tv,
    "plant": plant,
    "chair": chair,
    "bed": bed,
    "table": table,
    "coffee_table": coffee_table,
    "counter": counter,
    "fridge": fridge,
    "sink": sink,
    "oven": oven,
    "bookshelf": bookshelf,
    "lamp": lamp,
    "bathtub": bathtub,
    "shower": shower,
    "desk": desk,
    "wardrobe": wardrobe,
    "nightstand": nightstand,
    "armchair": armchair,
    "dresser": dresser,
    "washing_machine": washing_machine,
}


def object_parts(obj: ObjectInstance) -> list[Part]:
    """The primitive parts of one object, in world coordinates (owner = the object's id)."""
    drawing = _Drawing(obj)
    builder = BUILDERS.get(obj.category)
    if builder is None:  # an unknown category never passes validation; draw a box regardless
        drawing.box(-drawing.w / 2, drawing.w / 2, -drawing.d / 2, drawing.d / 2, 0.0, drawing.h, drawing.main)
    else:
        builder(drawing)
    return drawing.parts
