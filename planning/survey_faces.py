"""Generated rock faces for the survey's tests and benchmark: a flat wall, curved faces
with buttresses and overhanging ledges (seeded), and a prior shifted from the truth.

A curved face is a surface over (s, z) — s along the face [m], z up [m] — pushed out of a
curved base line by an offset field g(s, z) [m]:

    P(s, z) = B(s) + g(s, z) · n(s) + z · e_z,

with B(s) = (s − L/2, σ (1 − (2s/L − 1)²), 0) a parabola of sagitta σ (σ > 0: the middle
stands out, a promontory; σ < 0: a bay) and n(s) its horizontal unit normal, out of the
rock (≈ +y).  The offset is the sum of

- a lean λ z (λ > 0: the whole face overhangs);
- buttresses: ribs j exp(−½((s − s_k)/w)²)(1 − τ z/H) standing j out of the face;
- ledges: slabs jutting j out between heights z₀ and z₁ over a stretch of s, their edges
  logistic steps (0.25 m wide under the ledge — a roof facing down —, 0.6 m on top);
- roughness: three sinusoids of 5–20 cm.

Each column of constant s is resampled by arc length in its (g, z) plane, so a roof gets
as many triangles per metre as a wall.  The face is open (no ground, no top, no sides) and
every triangle's normal has a positive component along n(s): the face is a graph over the
base surface, with nothing hidden behind it that a camera in front could not reach.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.planning.survey_types import Face

__all__ = [
    "CurvedFace",
    "FaceFeature",
    "curved_face",
    "facing_direction_W",
    "flat_wall",
    "prior_shift_W",
    "shifted_face",
]


@dataclass(frozen=True)
class FaceFeature:
    """One buttress or ledge of a generated face, in the face's (s, z) coordinates.

    Attributes
    ----------
    kind : str
        ``"buttress"`` or ``"ledge"``.
    along_m : tuple of float
        (from, to) along the face [m] (a buttress: ±2 of its widths w).
    z_m : tuple of float
        (from, to) heights [m].
    jut_m : float
        How far it stands out of the face at its strongest [m].
    """

    kind: str
    along_m: tuple[float, float]
    z_m: tuple[float, float]
    jut_m: float


@dataclass(frozen=True)
class CurvedFace:
    """A generated face, with what it was made of.

    Attributes
    ----------
    face : Face
    features : tuple of FaceFeature
    sagitta_m : float
        Plan curvature: the middle of the base line stands this far out of its ends [m].
    lean : float
        Outward lean [m per m of height] (> 0 overhangs).
    """

    face: Face
    features: tuple[FaceFeature, ...]
    sagitta_m: float
    lean: float


def flat_wall(
    width_m: float, height_m: float, resolution_m: float = 0.5, *, y_m: float = 0.0,
    z0_m: float = 0.0,
) -> Face:  # fmt: skip
    """A vertical wall in the plane y = ``y_m``, x ∈ [−W/2, W/2], z ∈ [z0, z0 + H] [m],
    facing +y, in square cells of at most ``resolution_m`` cut into two triangles each."""
    for name, value in (("width_m", width_m), ("height_m", height_m),
                        ("resolution_m", resolution_m)):  # fmt: skip
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name}: expected a length > 0 [m], got {value!r}")
    nx, nz = math.ceil(width_m / resolution_m - 1e-9), math.ceil(height_m / resolution_m - 1e-9)
    x = np.linspace(-0.5 * width_m, 0.5 * width_m, nx + 1)
    z = np.linspace(z0_m, z0_m + height_m, nz + 1)
    xx, zz = np.meshgrid(x, z, indexing="ij")
    vertices = np.column_stack([xx.ravel(), np.full(xx.size, y_m), zz.ravel()])
    return Face.from_mesh(vertices, _grid_triangles(nx + 1, nz + 1))


def curved_face(
    rng: np.random.Generator,
    *,
    length_m: float = 40.0,
    height_m: float = 20.0,
    resolution_m: float = 0.5,
    buttresses: int = 2,
    ledges: int = 1,
) -> CurvedFace:
    """A curved rock face (see the module docstring), drawn from ``rng``.

    Parameters
    ----------
    rng : numpy.random.Generator
    length_m, height_m : float
        Extent along the base line and height [m], each ≥ 8 m.
    resolution_m : float
        Spacing of the columns along the face where it is steepest across them, and the
        arc-length step up each column [m], in (0, 2]: triangle edges are about this long
        (a diagonal, or a cell sheared where a column is much longer than its neighbour,
        up to about twice).
    buttresses, ledges : int
        How many of each (≥ 0).  Buttresses sit one per slot of [0.1 L, 0.9 L], stand
        1.5–3 m out, w = 1.2–2.5 m, tapering by up to half towards the top; ledges are
        6–12 m long, jut 1–2.5 m, with their underside at 40–70 % of the height and 2–4 m
        thick.  The face's sagitta is drawn in ±10 % of its length, its lean in
        [−0.2, 0.1].
    """
    for name, value in (("length_m", length_m), ("height_m", height_m)):
        if not (math.isfinite(value) and value >= 8.0):
            raise ValueError(f"{name}: expected a length >= 8 m, got {value!r}")
    if not (math.isfinite(resolution_m) and 0.0 < resolution_m <= 2.0):
        raise ValueError(f"resolution_m: expected (0, 2] m, got {resolution_m!r}")
    for name, count in (("buttresses", buttresses), ("ledges", ledges)):
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise ValueError(f"{name}: expected an integer >= 0, got {count!r}")
    L, H = float(length_m), float(height_m)
    sagitta = rng.uniform(-0.1, 0.1) * L
    lean = rng.uniform(-0.2, 0.1)
    # one stream per kind of feature: the number of buttresses does not move the ledges
    rib_rng, slab_rng, rough_rng = rng.spawn(3)
    features: list[FaceFeature] = []
    ribs = []
    edges = np.linspace(0.1 * L, 0.9 * L, buttresses + 1)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        s_k = rib_rng.uniform(a + 0.2 * (b - a), b - 0.2 * (b - a))
        jut, w = rib_rng.uniform(1.5, 3.0), rib_rng.uniform(1.2, 2.5)
        taper = rib_rng.uniform(0.0, 0.5)
        ribs.append((s_k, jut, w, taper))
        features.append(FaceFeature("buttress", (s_k - 2 * w, s_k + 2 * w), (0.0, H), jut))
    slabs = []
    for _ in range(ledges):
        s_k, span = slab_rng.uniform(0.2 * L, 0.8 * L), slab_rng.uniform(6.0, 12.0)
        z0 = slab_rng.uniform(0.4, 0.7) * H
        z1 = min(z0 + slab_rng.uniform(2.0, 4.0), H - 1.0)
        jut = slab_rng.uniform(1.0, 2.5)
        slabs.append((s_k - 0.5 * span, s_k + 0.5 * span, z0, z1, jut))
        features.append(FaceFeature("ledge", (s_k - 0.5 * span, s_k + 0.5 * span), (z0, z1), jut))
    rough = [
        (rough_rng.uniform(0.05, 0.2), 2 * math.pi / rough_rng.uniform(3.0, 10.0),
         2 * math.pi / rough_rng.uniform(3.0, 10.0), rough_rng.uniform(0, 2 * math.pi),
         rough_rng.uniform(0, 2 * math.pi))
        for _ in range(3)
    ]  # fmt: skip

    def offset_m(s: NDArray[np.float64], z: NDArray[np.float64]) -> NDArray[np.float64]:
        g = lean * z
        for s_k, jut, w, taper in ribs:
            g = g + jut * np.exp(-0.5 * ((s - s_k) / w) ** 2) * (1.0 - taper * z / H)
        for s_a, s_b, z0, z1, jut in slabs:
            window = _step((s - s_a) / 0.5) * (1.0 - _step((s - s_b) / 0.5))
            g = g + jut * window * _step((z - z0) / 0.25) * (1.0 - _step((z - z1) / 0.6))
        for amp, ks, kz, ps, pz in rough:
            g = g + amp * np.sin(ks * s + ps) * np.sin(kz * z + pz)
        return np.asarray(g)

    vertices, n_s, n_t = _sweep(offset_m, L, H, sagitta, resolution_m)
    face = Face.from_mesh(vertices, _grid_triangles(n_s, n_t))
    return CurvedFace(face, tuple(features), float(sagitta), float(lean))


def _sweep(
    offset_m: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]],
    L: float,
    H: float,
    sagitta: float,
    res: float,
) -> tuple[NDArray[np.float64], int, int]:
    """Vertices of the face, column by column of s, each column resampled by arc length."""
    s = _columns(offset_m, L, H, sagitta, res)
    n_s = len(s)
    z_fine = np.linspace(0.0, H, math.ceil(8.0 * H / res) + 1)
    g_fine = offset_m(s[:, None], z_fine[None, :])  # (n_s, n_fine)
    arc = np.concatenate(
        [np.zeros((n_s, 1)), np.cumsum(np.hypot(np.diff(g_fine, axis=1), np.diff(z_fine)), 1)],
        axis=1,
    )
    n_t = math.ceil(arc[:, -1].max() / res) + 1
    x = s - 0.5 * L
    base_y = sagitta * (1.0 - (2.0 * x / L) ** 2)
    slope = -8.0 * sagitta * x / L**2  # d base_y / dx
    normal = np.column_stack([-slope, np.ones(n_s)]) / np.hypot(slope, 1.0)[:, None]
    vertices = np.empty((n_s, n_t, 3))
    for i in range(n_s):
        at = np.linspace(0.0, arc[i, -1], n_t)
        z = np.interp(at, arc[i], z_fine)
        g = np.interp(at, arc[i], g_fine[i])
        vertices[i, :, 0] = x[i] + g * normal[i, 0]
        vertices[i, :, 1] = base_y[i] + g * normal[i, 1]
        vertices[i, :, 2] = z
    return vertices.reshape(-1, 3), n_s, n_t


def _columns(
    offset_m: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]],
    L: float,
    H: float,
    sagitta: float,
    res: float,
) -> NDArray[np.float64]:
    """Values of s for the columns, ``res`` apart along the face where it is steepest in s
    (a buttress's flank gets more columns than a flat stretch)."""
    s_fine = np.linspace(0.0, L, math.ceil(8.0 * L / res) + 1)
    z_probe = np.linspace(0.0, H, math.ceil(H / res) + 1)
    dg = np.abs(np.diff(offset_m(s_fine[:, None], z_probe[None, :]), axis=0)).max(axis=1)
    x_mid = 0.5 * (s_fine[1:] + s_fine[:-1]) - 0.5 * L
    plan = np.diff(s_fine) * np.hypot(1.0, 8.0 * sagitta * x_mid / L**2)  # along the base
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(plan, dg))])
    n_s = math.ceil(arc[-1] / res) + 1
    return np.asarray(np.interp(np.linspace(0.0, arc[-1], n_s), arc, s_fine))


def _step(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """The logistic step 1 / (1 + e^−x), written with tanh (no overflow)."""
    return np.asarray(0.5 * (1.0 + np.tanh(0.5 * x)))


def _grid_triangles(n_a: int, n_b: int) -> NDArray[np.int64]:
    """Two triangles per cell of an ``n_a × n_b`` vertex grid (index a·n_b + b), wound so
    that the normal is (b direction) × (a direction): +y for a along x and b up z."""
    a, b = np.meshgrid(np.arange(n_a - 1), np.arange(n_b - 1), indexing="ij")
    v00 = (a * n_b + b).ravel()
    v01, v10, v11 = v00 + 1, v00 + n_b, v00 + n_b + 1
    return np.concatenate([np.column_stack([v00, v01, v10]), np.column_stack([v10, v01, v11])])


def facing_direction_W(face: Face) -> NDArray[np.float64]:
    """(3,) unit horizontal direction the face looks towards: the horizontal part of its
    area-weighted mean normal.  ValueError when the face has none (it faces up or down)."""
    mean = (face.normals_W * face.areas_m2[:, None]).sum(axis=0) / face.area_m2
    horizontal = math.hypot(mean[0], mean[1])
    if horizontal < 0.1:
        raise ValueError(
            f"face: its mean normal {np.round(mean, 2).tolist()} has no horizontal direction "
            "to face (a steep face is needed)"
        )
    return np.array([mean[0] / horizontal, mean[1] / horizontal, 0.0])


def shifted_face(face: Face, offset_W: ArrayLike) -> Face:
    """``face`` moved by ``offset_W`` ((3,) float, metres, world ENU): the truth when the
    prior is ``face`` (or the other way round)."""
    d = np.asarray(offset_W, dtype=np.float64)
    if d.shape != (3,) or not np.all(np.isfinite(d)):
        raise ValueError(f"offset_W: expected 3 finite numbers [m], got {d.tolist()}")
    return Face(face.vertices_W + d, face.triangles, face.normals_W, face.areas_m2)


def prior_shift_W(
    rng: np.random.Generator, face: Face, min_m: float = 1.0, max_m: float = 2.0
) -> NDArray[np.float64]:
    """(3,) float64 [m]: a random shift of ``min_m``–``max_m`` for a face's prior.

    Mostly along the face's facing direction (:func:`facing_direction_W`; towards or away
    from the cameras with equal odds — the prior puts the rock too far or too near), with
    up to half that much along the face and up to 0.3 of it vertically.
    """
    if not (math.isfinite(min_m) and math.isfinite(max_m) and 0.0 <= min_m <= max_m):
        raise ValueError(f"min_m, max_m: expected 0 <= min_m <= max_m, got {min_m!r}, {max_m!r}")
    out = facing_direction_W(face)
    along = np.array([-out[1], out[0], 0.0])
    direction = (rng.choice([-1.0, 1.0]) * out + rng.uniform(-0.5, 0.5) * along
                 + rng.uniform(-0.3, 0.3) * np.array([0.0, 0.0, 1.0]))  # fmt: skip
    return np.asarray(rng.uniform(min_m, max_m) * direction / np.linalg.norm(direction))
