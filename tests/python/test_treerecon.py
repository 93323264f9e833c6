"""The Python module (bindings/python) on tiny synthetic inputs with known answers."""
import math
import os

import numpy as np
import pytest

import treerecon

SOURCE = os.environ.get("TREERECON_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))


def cylinder_cloud(radius=0.15, height=3.0, n=6000, seed=1):
    """Points on a vertical cylinder's surface (a branchless stem), Z up."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 2 * math.pi, n)
    z = rng.uniform(0, height, n)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), z])


def drawn_tree(w=160, h=240):
    """A trunk under an elliptic crown, standing on the bottom row."""
    y, x = np.mgrid[0:h, 0:w]
    crown = ((x - w / 2) / (0.4 * w)) ** 2 + ((y - 0.38 * h) / (0.33 * h)) ** 2 <= 1
    trunk = (np.abs(x - w / 2) <= 6) & (y > 0.38 * h)
    return (crown | trunk).astype(np.uint8) * 255


def test_cloud_of_a_stem_gives_its_radius():
    t = treerecon.tree_from_cloud(cylinder_cloud(), leaves=False)
    assert t.vertices.ndim == 2 and t.vertices.shape[1] == 3
    assert t.faces.shape[1] == 3 and t.faces.max() < len(t.vertices)
    sk = t.skeleton
    assert sk["nodes"].shape == (len(sk["parents"]), 3) and (sk["parents"] == -1).sum() == 1
    cyl = t.cylinders
    assert {"radius", "length", "start_x", "branch", "parent", "SurfCov"} <= set(cyl)
    # The stem's cylinders (branch 1) have the known radius.
    stem = cyl["radius"][cyl["branch"] == 1]
    assert abs(float(np.median(stem)) - 0.15) < 0.015
    assert abs(t.summary["dbh"] - 0.30) < 0.03
    assert "qsm" in t.report["metrics"]


def test_units_and_progress_callback_and_save(tmp_path):
    steps = []
    t = treerecon.tree_from_cloud(cylinder_cloud() * 100.0, units="cm", leaves=False,
                                  progress=lambda step, done, total: steps.append(step))
    assert steps, "the callback saw no step"
    assert abs(t.summary["dbh"] - 0.30) < 0.03
    out = tmp_path / "tree.glb"
    t.save(str(out))
    assert out.read_bytes()[:4] == b"glTF"


def test_progress_returning_false_cancels():
    with pytest.raises(treerecon.Cancelled):
        treerecon.tree_from_cloud(cylinder_cloud(), leaves=False, progress=lambda *a: False)


def test_errors_are_python_exceptions(tmp_path):
    with pytest.raises(ValueError):
        treerecon.tree_from_cloud(np.zeros((10, 2)))
    with pytest.raises(ValueError):
        treerecon.tree_from_cloud(cylinder_cloud(), units="yards")
    with pytest.raises(OSError):
        treerecon.read_point_cloud(str(tmp_path / "missing.xyz"))


def test_mask_array_gives_a_tree_with_levels_of_detail(tmp_path):
    t = treerecon.tree_from_mask(drawn_tree(), height=8.0, lod=True, measure=True)
    assert t.lod_count == 3
    v0, f0 = t.lod(0)
    v2, f2 = t.lod(2)
    assert len(f0) > len(f2) > 0
    assert t.report["metrics"]["iou_mask"] >= 0.6
    # Y up, metres: the tree is about the requested height.
    assert abs(float(t.vertices[:, 1].max() - t.vertices[:, 1].min()) - 8.0) < 1.5
    t.save(str(tmp_path / "tree.obj"))
    assert (tmp_path / "tree.obj").exists()


def test_photo_path_and_readers_writers(tmp_path):
    t = treerecon.tree_from_photo(os.path.join(SOURCE, "examples", "tree_mask.png"), seed=3)
    assert len(t.faces) > 100
    pts = treerecon.read_point_cloud(os.path.join(SOURCE, "examples", "scan_small.xyz"))
    assert pts.dtype == np.float64 and pts.shape[1] == 3 and len(pts) > 100
    treerecon.write_mesh(str(tmp_path / "tri.ply"), np.eye(3, dtype=np.float32), np.array([[0, 1, 2]]))
    assert (tmp_path / "tri.ply").stat().st_size > 0
    with pytest.raises(ValueError):
        treerecon.write_mesh(str(tmp_path / "bad.ply"), np.eye(3), np.array([[0, 1, 3]]))
