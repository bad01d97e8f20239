"""Products as data: parts with size, colour and pose in the product frame, and what each
rests on."""

from __future__ import annotations

from pydantic import BaseModel, Field


class PartSpec(BaseModel):
    """One rigid part, modelled as a box."""

    id: str  # unique within the product, e.g. "cell_1"
    name: str  # what a person calls it: "lid", "cell", "case"
    type: str  # shape class used by the decoder's names
    color: str  # colour name, one of app.vision.colors.COLOR_RGB
    size: tuple[float, float, float]  # full extents x, y, z in metres
    position: tuple[float, float, float]  # centre in the product frame (z up from the table)
    mass: float = 0.3
    rests_on: list[str] = Field(default_factory=list)  # ids of parts below; empty for the base
    # Metres around the top face's centre where a suction cup cannot seal (a hole, a raised
    # label): a cup whose centre lands there leaks. 0: the whole top face holds a cup.
    no_seal_radius: float = Field(0.0, ge=0.0)


class ProductSpec(BaseModel):
    """A product: its parts, bottom-up; the part with no support is the base that stays."""

    name: str
    title: str
    parts: list[PartSpec]
    task: str = "Disassemble the battery pack"  # the one-sentence task its jobs usually get

    def part(self, part_id: str) -> PartSpec:
        """The part with this id."""
        for p in self.parts:
            if p.id == part_id:
                return p
        raise KeyError(part_id)

    @property
    def base(self) -> PartSpec:
        """The part that rests on nothing (the case); it is never removed."""
        return next(p for p in self.parts if not p.rests_on)

    def removal_order(self) -> list[str]:
        """Ground-truth order: a part comes off only once nothing rests on it; top first."""
        remaining = [p for p in self.parts if p.rests_on]
        order: list[str] = []
        while remaining:
            free = [p for p in remaining if not any(p.id in q.rests_on for q in remaining)]
            if not free:
                raise ValueError("rests_on has a cycle: no part can come off first")
            free.sort(key=lambda p: -(p.position[2] + p.size[2] / 2))
            order.append(free[0].id)
            remaining.remove(free[0])
        return order


TOUCH_TOL = 0.002  # m: how far a part's bottom may be from the top of what it rests on


def _bounds(part: PartSpec) -> tuple[list[float], list[float]]:
    lo = [c - d / 2 for c, d in zip(part.position, part.size, strict=True)]
    hi = [c + d / 2 for c, d in zip(part.position, part.size, strict=True)]
    return lo, hi


def validate_product(spec: ProductSpec) -> None:
    """Raise ValueError unless the spec is buildable: one base on the table, every other part
    sitting on the parts it names (nothing floats), no two parts overlapping (parts fit)."""
    from app.vision.colors import COLOR_RGB

    ids = [p.id for p in spec.parts]
    if len(set(ids)) != len(ids):
        raise ValueError(f"part ids must be unique: {ids}")
    bases = [p.id for p in spec.parts if not p.rests_on]
    if len(bases) != 1:
        raise ValueError(f"exactly one part must rest on nothing (the base); got {bases}")
    for part in spec.parts:
        if part.color not in COLOR_RGB:
            raise ValueError(f"{part.id}: unknown colour {part.color!r}; known: "
                             f"{', '.join(COLOR_RGB)}")
        if min(part.size) <= 0 or part.mass <= 0:
            raise ValueError(f"{part.id}: sizes and mass must be positive")
        lo, hi = _bounds(part)
        if not part.rests_on and abs(lo[2]) > TOUCH_TOL:
            raise ValueError(f"{part.id}: the base must stand on the table (bottom at z = 0, "
                             f"not {lo[2]:.3f})")
        for sid in part.rests_on:
            if sid not in ids or sid == part.id:
                raise ValueError(f"{part.id} rests on unknown part {sid!r}")
            slo, shi = _bounds(spec.part(sid))
            if abs(lo[2] - shi[2]) > TOUCH_TOL:
                raise ValueError(f"{part.id} floats: its bottom is at z = {lo[2]:.3f} but the "
                                 f"top of {sid} is at z = {shi[2]:.3f}")
            if any(min(hi[k], shi[k]) - max(lo[k], slo[k]) <= 0 for k in (0, 1)):
                raise ValueError(f"{part.id} does not overlap {sid} in plan view")
        if part.rests_on:  # the centre of mass must lie over what carries it, or it tips
            sups = [_bounds(spec.part(sid)) for sid in part.rests_on]
            for k in (0, 1):
                if not (min(b[0][k] for b in sups) <= part.position[k]
                        <= max(b[1][k] for b in sups)):
                    raise ValueError(f"{part.id} would tip: its centre is not over "
                                     f"{', '.join(part.rests_on)}")
    for i, a in enumerate(spec.parts):
        alo, ahi = _bounds(a)
        for b in spec.parts[i + 1:]:
            blo, bhi = _bounds(b)
            if all(min(ahi[k], bhi[k]) - max(alo[k], blo[k]) > TOUCH_TOL for k in range(3)):
                raise ValueError(f"{a.id} and {b.id} overlap: parts must not intersect")
    spec.removal_order()  # a cycle in rests_on would never finish; removal_order checks it


CASE_H = 0.06
CELL_H = 0.05
LID_H = 0.015


def _case(size_xy: tuple[float, float], color: str = "gray", name: str = "case",
          h: float = CASE_H, mass: float = 2.0) -> PartSpec:
    return PartSpec(id="case", name=name, type="case", color=color, size=(*size_xy, h),
                    position=(0.0, 0.0, h / 2), mass=mass)


def _cell(pid: str, xy: tuple[float, float], size_xy: tuple[float, float], layer: int,
          rests_on: list[str], base_h: float = CASE_H) -> PartSpec:
    z = base_h + CELL_H * layer + CELL_H / 2
    return PartSpec(id=pid, name="cell", type="cell", color="green", size=(*size_xy, CELL_H),
                    position=(*xy, z), mass=0.5, rests_on=rests_on)


def _lid(size_xy: tuple[float, float], layers: int, rests_on: list[str]) -> PartSpec:
    z = CASE_H + CELL_H * layers + LID_H / 2
    return PartSpec(id="lid", name="lid", type="lid", color="blue", size=(*size_xy, LID_H),
                    position=(0.0, 0.0, z), mass=0.2, rests_on=rests_on)


# Side-by-side cells keep a gap of at least 2 cm so the oblique camera sees them apart, and
# every top face is at least 10 x 10 cm so the 3 cm suction cup always lands on a flat area.
SB = ProductSpec(name="SB", title="Single-battery EV pack", parts=[
    _case((0.30, 0.20)),
    _cell("cell", (0.0, 0.0), (0.20, 0.12), 0, ["case"]),
    _lid((0.26, 0.16), 1, ["cell"]),
])

_DB_CELL = (0.12, 0.16)
_DB_X = 0.075  # 3 cm gap between the two cells

DB = ProductSpec(name="DB", title="Double-battery EV pack", parts=[
    _case((0.34, 0.22)),
    _cell("cell_1", (-_DB_X, 0.0), _DB_CELL, 0, ["case"]),
    _cell("cell_2", (_DB_X, 0.0), _DB_CELL, 0, ["case"]),
    _lid((0.31, 0.19), 1, ["cell_1", "cell_2"]),
])

# Double stack: the second layer rests directly on the first cells.
SBDS = ProductSpec(name="SBDS", title="Single-battery double-stack EV pack", parts=[
    _case((0.30, 0.20)),
    _cell("cell_1", (0.0, 0.0), (0.20, 0.12), 0, ["case"]),
    _cell("cell_2", (0.0, 0.0), (0.20, 0.12), 1, ["cell_1"]),
    _lid((0.26, 0.16), 2, ["cell_2"]),
])

DBDS = ProductSpec(name="DBDS", title="Double-battery double-stack EV pack", parts=[
    _case((0.34, 0.22)),
    _cell("cell_1", (-_DB_X, 0.0), _DB_CELL, 0, ["case"]),
    _cell("cell_2", (_DB_X, 0.0), _DB_CELL, 0, ["case"]),
    _cell("cell_3", (-_DB_X, 0.0), _DB_CELL, 1, ["cell_1"]),
    _cell("cell_4", (_DB_X, 0.0), _DB_CELL, 1, ["cell_2"]),
    _lid((0.31, 0.19), 2, ["cell_3", "cell_4"]),
])

_FB_CELL = (0.12, 0.10)
_FB_XY = (0.075, 0.0625)  # gaps of 3 cm (x) and 2.5 cm (y)

FB = ProductSpec(name="FB", title="Four-battery EV pack", parts=[
    _case((0.34, 0.28)),
    *[_cell(f"cell_{i + 1}", (sx * _FB_XY[0], sy * _FB_XY[1]), _FB_CELL, 0, ["case"])
      for i, (sx, sy) in enumerate([(-1, 1), (1, 1), (-1, -1), (1, -1)])],
    _lid((0.31, 0.25), 1, ["cell_1", "cell_2", "cell_3", "cell_4"]),
])

_DEV_CASE_H = 0.04
_BOARD_H = 0.012
_BATT_H = 0.03
_DEV_LID_H = 0.012

# The paper's physical demo: a Raspberry Pi board on a black case, a silver battery on the board
# and a lid on top. The knowledge library will later forbid touching the board and the case;
# until then the ground-truth order removes the board too.
DEVICE = ProductSpec(name="DEVICE", title="Small electronic device",
                     task="Disassemble the electronic device", parts=[
    _case((0.22, 0.16), color="black", h=_DEV_CASE_H, mass=1.0),
    PartSpec(id="board", name="board", type="board", color="green", size=(0.17, 0.11, _BOARD_H),
             position=(0.0, 0.0, _DEV_CASE_H + _BOARD_H / 2), mass=0.1, rests_on=["case"]),
    PartSpec(id="battery", name="battery", type="cell", color="silver",
             size=(0.11, 0.07, _BATT_H),
             position=(0.0, 0.0, _DEV_CASE_H + _BOARD_H + _BATT_H / 2), mass=0.2,
             rests_on=["board"]),
    PartSpec(id="lid", name="lid", type="lid", color="orange", size=(0.18, 0.12, _DEV_LID_H),
             position=(0.0, 0.0, _DEV_CASE_H + _BOARD_H + _BATT_H + _DEV_LID_H / 2), mass=0.1,
             rests_on=["battery"]),
])

# DB's cells packed 5 mm apart, beyond the 2 cm rule above on purpose: no room for a finger
# between them (the jaws cannot take them; the cup can), and the camera must still tell them
# apart.
_DBP_X = 0.0625

DBP = ProductSpec(name="DBP", title="Double-battery EV pack, cells packed", parts=[
    _case((0.30, 0.22)),
    _cell("cell_1", (-_DBP_X, 0.0), _DB_CELL, 0, ["case"]),
    _cell("cell_2", (_DBP_X, 0.0), _DB_CELL, 0, ["case"]),
    _lid((0.27, 0.19), 1, ["cell_1", "cell_2"]),
])

PRODUCTS: dict[str, ProductSpec] = {p.name: p for p in (SB, DB, SBDS, DBDS, FB, DEVICE, DBP)}


def get_product(name: str) -> ProductSpec:
    """The product spec by name; KeyError lists nothing, callers list `PRODUCTS`."""
    return PRODUCTS[name]
