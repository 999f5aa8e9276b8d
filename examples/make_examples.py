"""Generate the bundled example meshes (deterministic; rerun to recreate them).

- ``torus_holes.obj``: a torus (2304 faces) with three holes punched in it and
  one patch of faces flipped, so it has boundary loops and misoriented edges.
- ``spheres_soup.stl``: two overlapping unit spheres as a binary STL, which is
  a triangle soup until welded; the spheres intersect each other.
- ``box_wing.obj``: a box (192 faces) with an open, cambered 800-face wing through it, a thin
  sheet that w = 1/2 does not see (issue 20).

Run: ``python examples/make_examples.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from meshfix import synthetic
from meshfix.io import write_mesh

HERE = Path(__file__).resolve().parent


def torus_holes():
    """Torus around z (R = 1, r = 0.35) with holes on the outside, the top and the inside, and a flipped patch."""
    V, F = synthetic.torus(R=1.0, r=0.35, n_major=48, n_minor=24)
    holes = np.array([[1.35, 0.0, 0.0], [0.0, 1.0, 0.35], [0.0, -0.65, 0.0]])
    V, F = synthetic.remove_faces(V, F, holes, 0.2)
    return synthetic.flip_patch(V, F, [-1.35, 0.0, 0.0], 0.3)


def spheres_soup():
    """Two overlapping unit spheres, centres 0.8 apart (640 faces)."""
    return synthetic.overlapping_spheres(offset=0.8, subdivisions=2)


def box_wing():
    """A unit box with a cambered open wing (camber 0.08) through it (992 faces)."""
    V, F, _ = synthetic.box_with_wing(0.08)
    return V, F


def main() -> None:
    for name, mesh in (("torus_holes.obj", torus_holes()), ("spheres_soup.stl", spheres_soup()),
                       ("box_wing.obj", box_wing())):
        path = write_mesh(HERE / name, mesh)
        print(f"wrote {path.relative_to(HERE.parent)}: {len(mesh[1])} faces")


if __name__ == "__main__":
    main()
