"""The orbit camera: framing that fills the image, the automatic up axis, a visible fov."""

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.trace import auto_up, orbit_camera
from meshfix.trace.camera import FIT_MARGIN


def _rotation(seed):
    q = np.random.default_rng(seed).normal(size=4)
    a, b, c, d = q / np.linalg.norm(q)
    return np.array([[a*a+b*b-c*c-d*d, 2*(b*c-a*d), 2*(b*d+a*c)],
                     [2*(b*c+a*d), a*a-b*b+c*c-d*d, 2*(c*d-a*b)],
                     [2*(b*d-a*c), 2*(c*d+a*b), a*a-b*b-c*c+d*d]])


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("size", [(800, 600), (300, 500), (64, 64)])
def test_framing_fills_the_image(seed, size):
    """Every framed point projects inside the image, and the projection spans at least 60% of the
    image along its tighter direction (it touches the margin there), for random views and shapes."""
    rng = np.random.default_rng(seed)
    V = (rng.normal(size=(500, 3)) * rng.uniform(0.2, 3, size=3)) @ _rotation(seed).T + rng.normal(size=3) * 10
    view = (rng.uniform(-180, 180), rng.uniform(-80, 80))
    fov = rng.uniform(10, 100)
    corners = np.array([[x, y, z] for x in (V[:, 0].min(), V[:, 0].max()) for y in (V[:, 1].min(), V[:, 1].max())
                        for z in (V[:, 2].min(), V[:, 2].max())])
    for points, framed in ((None, corners), (V, V)):
        cam = orbit_camera(np.stack([V.min(0), V.max(0)]), view=view, fov=fov, size=size, points=points)
        px, depth = cam.project(framed)
        assert (depth > 0).all()
        w, h = size
        assert (px[:, 0] >= 0).all() and (px[:, 0] <= w).all() and (px[:, 1] >= 0).all() and (px[:, 1] <= h).all()
        span = max(np.ptp(px[:, 0]) / w, np.ptp(px[:, 1]) / h)
        assert span >= 0.6
        assert span == pytest.approx(FIT_MARGIN, abs=0.02)
        # centred: equal margins on both sides of the tight direction
        tight = 0 if np.ptp(px[:, 0]) / w > np.ptp(px[:, 1]) / h else 1
        lo, hi = px[:, tight].min(), px[:, tight].max()
        assert lo == pytest.approx(size[tight] - hi, abs=0.02 * size[tight])


def test_framing_covers_most_of_the_shorter_side_for_a_round_mesh():
    """A sphere's projected vertices cover at least 60% of the image's shorter side, both ways round."""
    V, _ = synthetic.icosphere(3, radius=2.0, center=(5, -3, 1))
    for size in ((800, 600), (400, 700)):
        cam = orbit_camera(np.stack([V.min(0), V.max(0)]), size=size, points=V)
        px, _ = cam.project(V)
        assert min(np.ptp(px[:, 0]), np.ptp(px[:, 1])) >= 0.6 * min(size)


def test_project_inverts_rays():
    """Each pixel's ray, walked to any depth, projects back to that pixel's centre."""
    cam = orbit_camera([[-1, -2, -1], [1, 2, 3]], view=(40, 10), fov=50, size=(7, 5))
    o, d = cam.rays()
    px, depth = cam.project(o + 3.7 * d)
    cols, rows = np.meshgrid(np.arange(7) + 0.5, np.arange(5) + 0.5)
    assert np.allclose(px, np.column_stack([cols.ravel(), rows.ravel()]))
    assert (depth > 0).all()


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("thin", ["x", "y", "z"])
def test_auto_up_is_the_axis_of_least_extent(seed, thin):
    """A generated mesh flat along one axis (a slab, rotated about that axis by a random angle so its
    long axes differ) gets that axis as up, whichever it is and however the others compare."""
    rng = np.random.default_rng(seed)
    V, _ = synthetic.torus(n_major=24, n_minor=12)
    V = V * [rng.uniform(1.5, 4), rng.uniform(1.5, 4), rng.uniform(0.2, 0.5)]  # flat along z
    a = rng.uniform(0, 2 * np.pi)
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    V = V @ Rz.T
    axis = "xyz".index(thin)
    perm = {0: [2, 0, 1], 1: [0, 2, 1], 2: [0, 1, 2]}[axis]  # move the thin z into `thin`
    V = V[:, perm]
    assert auto_up(V) == thin
    assert auto_up(V, "model.ply") == thin  # PLY has no convention


def test_auto_up_follows_the_file_convention():
    """glTF/GLB and OBJ are y-up, STL and 3MF z-up, whatever the shape; a cube's tie goes to z."""
    V = np.array([[0, 0, 0], [1, 5, 0.1]])
    assert auto_up(V, "a.glb") == auto_up(V, "a.GLTF") == auto_up(V, "dir.x/a.obj") == "y"
    assert auto_up(V, "a.stl") == auto_up(V, "a.3mf") == "z"
    assert auto_up(np.array([[0, 0, 0], [1, 1, 1.0]])) == "z"
    assert auto_up(np.array([[0, 0, 0], [1, 0.3, 1.0]]), "a.off") == "y"


def test_up_axis_points_up_in_the_image():
    """With up=a, the +a end of a tall generated box projects above (smaller row) its −a end."""
    for a, ax in enumerate("xyz"):
        lo, hi = np.zeros(3), np.ones(3)
        hi[a] = 5
        cam = orbit_camera([lo, hi], up=ax, view=(30, 20))
        top, bottom = 0.5 * (lo + hi), 0.5 * (lo + hi)
        top[a], bottom[a] = 5, 0
        px, _ = cam.project(np.stack([top, bottom]))
        assert px[0, 1] < px[1, 1]
        assert abs(px[0, 0] - px[1, 0]) < 0.2 * abs(px[0, 1] - px[1, 1])


def test_fov_changes_the_perspective():
    """The framing holds at every fov, so the fov sets the distance: a wide fov stands closer, and the
    near corner of a cube projects larger relative to the far one than at a narrow fov."""
    box = [[-1, -1, -1], [1, 1, 1]]
    narrow, wide = orbit_camera(box, fov=10), orbit_camera(box, fov=90)
    assert np.linalg.norm(wide.eye) < 0.3 * np.linalg.norm(narrow.eye)
    # the edge nearest the eye against the one farthest from it, in pixels
    def ratio(cam):
        near = -np.sign(cam.forward)
        e1 = np.stack([near * [1, 1, 1], near * [1, 1, -1]])
        e2 = np.stack([-near * [1, 1, 1], -near * [1, 1, -1]])
        p1, _ = cam.project(e1)
        p2, _ = cam.project(e2)
        return np.linalg.norm(p1[0] - p1[1]) / np.linalg.norm(p2[0] - p2[1])
    assert ratio(wide) > 1.3 * ratio(narrow)
