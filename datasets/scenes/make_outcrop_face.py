"""Generate the bundled outcrop scene: a rock face mesh, its scene file, and a boulder mesh.

Writes, next to this script (deterministic: seeded with ``default_rng(seed)``):

* ``outcrop_face.ply`` — a closed (watertight) rock wall, 40 m along x, 15 m tall, about
  6 m thick. Its front face, seen from −y, is a height field y = f(x, z): near vertical
  (leaning back 0.08 m per metre of height), three buttresses reaching ≈ 4 m out toward the
  flight line, an overhang of ≈ 1.5 m over the top 4 m, and ≈ 0.3 m of roughness.
* ``outcrop_face.json`` — that wall plus three boulders (spheres) at its foot; start and
  goal 3.5 m in front of the face, so the straight line between them runs through two
  buttresses and a boulder.
* ``boulder.ply`` — a small lumpy closed rock (a perturbed icosphere) used by
  ``mixed.json``.

Run from anywhere: ``python datasets/scenes/make_outcrop_face.py [--seed 7]``. Only numpy is
needed; the meshes are binary little-endian PLY (float32 vertices, int32 indices).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

HERE = Path(__file__).resolve().parent


def write_ply(path: Path, vertices: NDArray[np.float64], triangles: NDArray[np.int64]) -> None:
    """Write a binary little-endian PLY triangle mesh (vertices [m], world ENU)."""
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(triangles)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    faces = np.zeros(len(triangles), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    faces["n"] = 3
    faces["v"] = triangles
    with path.open("wb") as stream:
        stream.write(header.encode("ascii"))
        stream.write(vertices.astype("<f4").tobytes())
        stream.write(faces.tobytes())


def face_front_y(
    x: NDArray[np.float64], z: NDArray[np.float64], rng: np.random.Generator
) -> NDArray[np.float64]:
    """y [m] of the wall's front surface at (x, z) [m]: lean, overhang, buttresses, roughness."""
    height_m = 15.0
    lean = 0.08 * z  # near vertical, leaning back
    t = np.clip((z - 11.0) / 4.0, 0.0, 1.0)
    overhang = -1.8 * t * t * (3.0 - 2.0 * t)  # smoothstep over the top 4 m
    buttresses = np.zeros_like(x)
    for x_b, depth_m, half_width_m in ((9.0, 4.2, 1.6), (20.0, 3.9, 1.8), (31.0, 4.5, 1.5)):
        taper = 1.0 - 0.35 * z / height_m  # narrower toward the top
        buttresses -= depth_m * taper * np.exp(-(((x - x_b) / half_width_m) ** 2))
    roughness = np.zeros_like(x)
    for _ in range(6):
        kx, kz = rng.uniform(2 * np.pi / 8.0, 2 * np.pi / 2.0, size=2)
        phase = rng.uniform(0.0, 2 * np.pi)
        roughness += 0.06 * np.sin(kx * x + kz * z + phase)
    return lean + overhang + buttresses + roughness


def rock_wall(rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Closed wall mesh: front height field, flat back at y = 6 m, side strips joining them."""
    xs = np.linspace(0.0, 40.0, 81)
    zs = np.linspace(0.0, 15.0, 31)
    gx, gz = np.meshgrid(xs, zs, indexing="ij")  # (nx, nz)
    nx, nz = gx.shape
    front = np.stack([gx, face_front_y(gx, gz, rng), gz], axis=-1).reshape(-1, 3)
    back = np.stack([gx, np.full_like(gx, 6.0), gz], axis=-1).reshape(-1, 3)
    vertices = np.concatenate([front, back])
    n_front = front.shape[0]

    def vid(i: int, k: int) -> int:
        return i * nz + k

    tris: list[tuple[int, int, int]] = []
    for i in range(nx - 1):
        for k in range(nz - 1):
            a, b, c, d = vid(i, k), vid(i + 1, k), vid(i + 1, k + 1), vid(i, k + 1)
            tris += [(a, b, c), (a, c, d)]  # front: normal toward −y
            tris += [
                (n_front + a, n_front + c, n_front + b),
                (n_front + a, n_front + d, n_front + c),
            ]  # back: normal toward +y
    # Boundary loop of the (x, z) grid in the front faces' winding: bottom (x up), right
    # (z up), top (x down), left (z down). Each side quad traverses a boundary edge the
    # other way round, so every edge is shared by exactly two triangles.
    loop = (
        [vid(i, 0) for i in range(nx - 1)]
        + [vid(nx - 1, k) for k in range(nz - 1)]
        + [vid(i, nz - 1) for i in range(nx - 1, 0, -1)]
        + [vid(0, k) for k in range(nz - 1, 0, -1)]
    )
    for a, b in zip(loop, loop[1:] + loop[:1], strict=True):
        tris += [(b, a, n_front + a), (b, n_front + a, n_front + b)]
    return vertices, np.array(tris, dtype=np.int64)


def boulder(
    rng: np.random.Generator, center_W: NDArray[np.float64], radius_m: float
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A closed lumpy rock: an icosphere subdivided twice, radii perturbed by ±12 %."""
    p = (1.0 + 5.0**0.5) / 2.0
    verts = [
        np.array(v, dtype=float)
        for v in (
            (-1, p, 0),
            (1, p, 0),
            (-1, -p, 0),
            (1, -p, 0),
            (0, -1, p),
            (0, 1, p),
            (0, -1, -p),
            (0, 1, -p),
            (p, 0, -1),
            (p, 0, 1),
            (-p, 0, -1),
            (-p, 0, 1),
        )
    ]
    faces = [
        (0, 11, 5),
        (0, 5, 1),
        (0, 1, 7),
        (0, 7, 10),
        (0, 10, 11),
        (1, 5, 9),
        (5, 11, 4),
        (11, 10, 2),
        (10, 7, 6),
        (7, 1, 8),
        (3, 9, 4),
        (3, 4, 2),
        (3, 2, 6),
        (3, 6, 8),
        (3, 8, 9),
        (4, 9, 5),
        (2, 4, 11),
        (6, 2, 10),
        (8, 6, 7),
        (9, 8, 1),
    ]
    for _ in range(2):
        midpoint: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int, midpoint: dict[tuple[int, int], int] = midpoint) -> int:
            key = (min(a, b), max(a, b))
            if key not in midpoint:
                verts.append(0.5 * (verts[a] + verts[b]))
                midpoint[key] = len(verts) - 1
            return midpoint[key]

        new_faces = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new_faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new_faces
    unit = np.array(verts)
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    radii = radius_m * (1.0 + rng.uniform(-0.12, 0.12, size=len(unit)))
    return center_W + unit * radii[:, None], np.array(faces, dtype=np.int64)


def scene_json(scene: dict[str, Any]) -> str:
    """Scene file text with one line per key and per obstacle (easy to read and diff)."""
    lines = [f"  {json.dumps(k)}: {json.dumps(v)}," for k, v in scene.items() if k != "obstacles"]
    obstacles = [f"    {json.dumps(ob)}" for ob in scene["obstacles"]]
    return "{\n" + "\n".join(lines) + '\n  "obstacles": [\n' + ",\n".join(obstacles) + "\n  ]\n}\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=7, help="random seed (default 7)")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)

    vertices, triangles = rock_wall(rng)
    write_ply(HERE / "outcrop_face.ply", vertices, triangles)
    rock_v, rock_t = boulder(rng, np.array([26.0, 0.5, 1.5]), 1.2)
    write_ply(HERE / "boulder.ply", rock_v, rock_t)

    scene = {
        "name": "outcrop_face",
        "bounds": {"min": [-6.0, -14.0, 0.0], "max": [46.0, 8.0, 22.0]},
        "start": [1.5, -3.5, 2.5],
        "goal": [38.5, -3.5, 4.0],
        "vehicle": {"radius_m": 0.35},
        "obstacles": [
            {"type": "mesh", "path": "outcrop_face.ply"},
            {"type": "sphere", "center": [14.5, -3.2, 1.1], "radius": 1.5},
            {"type": "sphere", "center": [25.5, -3.8, 0.9], "radius": 1.3},
            {"type": "sphere", "center": [36.0, -2.4, 0.6], "radius": 0.9},
        ],
    }
    (HERE / "outcrop_face.json").write_text(scene_json(scene))
    print(f"wrote {len(triangles)} + {len(rock_t)} triangles and outcrop_face.json to {HERE}")


if __name__ == "__main__":
    main()
