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


class ProductSpec(BaseModel):
    """A product: its parts, bottom-up; the part with no support is the base that stays."""

    name: str
    title: str
    parts: list[PartSpec]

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
            free.sort(key=lambda p: -(p.position[2] + p.size[2] / 2))
            order.append(free[0].id)
            remaining.remove(free[0])
        return order


CASE_H = 0.06
CELL_H = 0.05
LID_H = 0.015

SB = ProductSpec(
    name="SB",
    title="Single-battery EV pack",
    parts=[
        PartSpec(id="case", name="case", type="case", color="gray", size=(0.30, 0.20, CASE_H),
                 position=(0.0, 0.0, CASE_H / 2), mass=2.0),
        PartSpec(id="cell", name="cell", type="cell", color="green", size=(0.20, 0.12, CELL_H),
                 position=(0.0, 0.0, CASE_H + CELL_H / 2), mass=0.5, rests_on=["case"]),
        PartSpec(id="lid", name="lid", type="lid", color="blue", size=(0.26, 0.16, LID_H),
                 position=(0.0, 0.0, CASE_H + CELL_H + LID_H / 2), mass=0.2, rests_on=["cell"]),
    ],
)

PRODUCTS: dict[str, ProductSpec] = {SB.name: SB}


def get_product(name: str) -> ProductSpec:
    """The product spec by name; KeyError lists nothing, callers list `PRODUCTS`."""
    return PRODUCTS[name]
