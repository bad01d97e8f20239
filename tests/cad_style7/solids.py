"""Small 3D solids for the style-7 sheets: extruded profiles, decals and rigid placement."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# The painted colour of each allowed colour name (kept close to the names' usual look).
PAINT: dict[str, tuple[int, int, int]] = {
    "red": (200, 40, 40), "orange": (235, 130, 30), "yellow": (230, 210, 40),
    "green": (40, 170, 60), "cyan": (40, 190, 200), "blue": (40, 80, 200),
    "purple": (130, 60, 180), "pink": (230, 120, 170), "brown": (120, 75, 40),
    "black": (30, 30, 32), "gray": (110, 110, 115), "silver": (180, 180, 185),
    "white": (240, 240, 240),
}


@dataclass
class Face:
    """One planar polygon: outer loop then holes (each (N, 3)), its normal, group and colour."""

    loops: list
    normal: np.ndarray
    group: int
    rgb: np.ndarray
    decal: bool = False


def rot_x(deg: float) -> np.ndarray:
    """Rotation matrix about the x axis."""
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(deg: float) -> np.ndarray:
    """Rotation matrix about the y axis."""
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(deg: float) -> np.ndarray:
    """Rotation matrix about the z axis."""
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


AXIS = {"y": np.eye(3), "x": rot_z(-90), "z": rot_x(90)}


def newell(loop: np.ndarray) -> np.ndarray:
    """Unit normal of a planar loop by Newell's method."""
    nxt = np.roll(loop, -1, axis=0)
    n = np.array([np.sum((loop[:, 1] - nxt[:, 1]) * (loop[:, 2] + nxt[:, 2])),
                  np.sum((loop[:, 2] - nxt[:, 2]) * (loop[:, 0] + nxt[:, 0])),
                  np.sum((loop[:, 0] - nxt[:, 0]) * (loop[:, 1] + nxt[:, 1]))])
    return n / (np.linalg.norm(n) + 1e-12)


def circle_profile(r: float, n: int = 48) -> np.ndarray:
    """A circle of radius r sampled at n points, in (x, z)."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.c_[r * np.cos(t), r * np.sin(t)]


def rect_profile(sx: float, sz: float, r: float = 0.0, seg: int = 6) -> np.ndarray:
    """A rectangle sx by sz centred on the origin, corners rounded with radius r."""
    r = min(r, 0.49 * sx, 0.49 * sz)
    if r <= 0:
        return np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * [sx / 2, sz / 2]
    pts = []
    for cx, cz, a0 in ((sx / 2 - r, sz / 2 - r, 0), (-sx / 2 + r, sz / 2 - r, 90),
                       (-sx / 2 + r, -sz / 2 + r, 180), (sx / 2 - r, -sz / 2 + r, 270)):
        for a in np.radians(np.linspace(a0, a0 + 90, seg)):
            pts.append((cx + r * np.cos(a), cz + r * np.sin(a)))
    return np.array(pts)


def gear_profile(r: float, teeth: int, depth: float) -> np.ndarray:
    """A spur-gear outline: teeth of the given radial depth on a root circle."""
    p = 2 * np.pi / teeth
    pts = []
    for k in range(teeth):
        for frac, rad in ((0.0, r - depth), (0.35, r - depth), (0.5, r), (0.85, r)):
            a = (k + frac) * p
            pts.append((rad * np.cos(a), rad * np.sin(a)))
    return np.array(pts)


def blade_profile(r: float, hub: float, blades: int, n: int = 180) -> np.ndarray:
    """A fan rotor outline: lobed blades around a hub, star-shaped about the centre."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    bump = np.clip(np.cos(blades * (t + 0.12 * np.sin(blades * t)) / 2) ** 2, 0, 1) ** 1.4
    rad = hub + (r - hub) * bump
    return np.c_[rad * np.cos(t), rad * np.sin(t)]


def _walls(bot: np.ndarray, top: np.ndarray, outward: bool) -> list:
    """Side quads between two loops, with normals facing away from (or towards) the axis."""
    quads = []
    for i in range(len(bot)):
        j = (i + 1) % len(bot)
        quad = np.array([bot[i], bot[j], top[j], top[i]])
        n = newell(quad)
        mid = quad.mean(axis=0)
        radial = np.array([mid[0], 0.0, mid[2]])
        if (np.dot(n, radial) > 0) != outward:
            n = -n
        quads.append(([quad], n))
    return quads


def prism(profile: np.ndarray, height: float, bore: np.ndarray | None = None,
          taper: float = 1.0) -> list:
    """(loops, normal) pairs of a star-shaped profile extruded along +y, optionally bored."""
    def lift(p, y, k):
        """Profile points at height y, scaled by k."""
        return np.c_[p[:, 0] * k, np.full(len(p), y), p[:, 1] * k]

    bot, top = lift(profile, 0.0, 1.0), lift(profile, height, taper)
    holes_b = [lift(bore, 0.0, 1.0)] if bore is not None else []
    holes_t = [lift(bore, height, taper)] if bore is not None else []
    faces = [([bot] + holes_b, np.array([0.0, -1.0, 0.0])),
             ([top] + holes_t, np.array([0.0, 1.0, 0.0]))]
    faces += _walls(bot, top, outward=True)
    if bore is not None:
        faces += _walls(holes_b[0], holes_t[0], outward=False)
    return faces


@dataclass
class Part:
    """One physical component: its name, colour name, painted colour and faces."""

    name: str
    color: str
    rgb: np.ndarray = None
    faces: list = field(default_factory=list)
    groups: int = 0

    def __post_init__(self):
        """Fill the painted colour from the colour name when not given."""
        if self.rgb is None:
            self.rgb = np.array(PAINT[self.color], float)

    def add(self, raw: list, centre, rot=None, rgb=None, decal=False) -> None:
        """Place raw (loops, normal) pairs: rotate, move to centre and store as one group."""
        rot = np.eye(3) if rot is None else rot
        c = np.asarray(centre, float)
        colour = self.rgb if rgb is None else np.asarray(rgb, float)
        for loops, n in raw:
            self.faces.append(Face([lp @ rot.T + c for lp in loops], rot @ n, self.groups,
                                   colour, decal))
        self.groups += 1

    def solid(self, profile, height, centre, axis="y", bore=None, taper=1.0, rgb=None):
        """An extruded profile centred on centre, its extrusion along the named axis."""
        raw = [([lp - [0, height / 2, 0] for lp in loops], n)
               for loops, n in prism(profile, height, bore, taper)]
        self.add(raw, centre, AXIS[axis], rgb)

    def box(self, size, centre, r=0.0, axis="y", rgb=None):
        """A box (sx, sy, sz) centred on centre, vertical edges rounded with radius r."""
        sx, sy, sz = size
        if axis != "y":
            sx, sy, sz = (sy, sx, sz) if axis == "x" else (sx, sz, sy)
        self.solid(rect_profile(sx, sz, r), sy, centre, axis, rgb=rgb)

    def cyl(self, r, h, centre, axis="y", bore=0.0, taper=1.0, n=48, rgb=None):
        """A cylinder (or tube, or frustum) of radius r and length h along axis."""
        inner = circle_profile(bore, n) if bore > 0 else None
        self.solid(circle_profile(r, n), h, centre, axis, inner, taper, rgb)

    def tray(self, size, centre, wall):
        """An open-topped box: a floor and four walls, each its own solid."""
        sx, sy, sz = size
        cx, cy, cz = centre
        self.box((sx, wall, sz), (cx, cy - sy / 2 + wall / 2, cz))
        h, y = sy - wall, cy + wall / 2
        self.box((wall, h, sz), (cx - sx / 2 + wall / 2, y, cz))
        self.box((wall, h, sz), (cx + sx / 2 - wall / 2, y, cz))
        self.box((sx - 2 * wall, h, wall), (cx, y, cz - sz / 2 + wall / 2))
        self.box((sx - 2 * wall, h, wall), (cx, y, cz + sz / 2 - wall / 2))

    def decal(self, poly, origin, u, v, rgb=None, shade=0.6, holes=()):
        """A flat mark on a face through origin spanned by u, v (u x v points outwards)."""
        u, v = np.asarray(u, float), np.asarray(v, float)
        n = np.cross(u, v)
        o = np.asarray(origin, float) + 0.25 * n

        def lift(p):
            """Face coordinates to 3D points."""
            return o + np.outer(p[:, 0], u) + np.outer(p[:, 1], v)

        colour = self.rgb * shade if rgb is None else np.asarray(rgb, float)
        self.faces.append(Face([lift(poly)] + [lift(h) for h in holes], n, self.groups,
                               colour, True))
        self.groups += 1

    def move(self, rot=None, shift=(0, 0, 0)) -> None:
        """Rotate the whole part about the origin, then shift it."""
        rot = np.eye(3) if rot is None else rot
        for f in self.faces:
            f.loops = [lp @ rot.T + np.asarray(shift, float) for lp in f.loops]
            f.normal = rot @ f.normal

    def points(self) -> np.ndarray:
        """All vertices of the part, (N, 3)."""
        return np.vstack([lp for f in self.faces for lp in f.loops])


TOP = ((1, 0, 0), (0, 0, -1))     # (u, v) spanning a face that looks up (+y)
FRONT = ((1, 0, 0), (0, 1, 0))    # a face that looks towards +z
BACK = ((-1, 0, 0), (0, 1, 0))    # a face that looks towards -z
