"""crusher's Python API: crusher.Lattice and crusher.pygem.FFD against crusher's reference
data (PyGeM's own deformations, tests/data/peers/pygem), exactness, dtypes and layouts, the
GIL, and clear errors for bad input."""

import json
import os
import pathlib
import threading
import time

import numpy as np
import pytest

import crusher
from crusher.pygem import FFD

REPO = pathlib.Path(__file__).resolve().parents[2]
PYGEM_DATA = REPO / "tests" / "data" / "peers" / "pygem"


def rng_points(n, low=-0.2, high=1.2, seed=1):
    return np.random.default_rng(seed).uniform(low, high, size=(n, 3))


def moved_lattice(basis="bezier", dims=(4, 4, 4), seed=2):
    lattice = crusher.Lattice(dims, box_min=(0, 0, 0), box_max=(1, 1, 1), basis=basis)
    lattice.offsets[...] = np.random.default_rng(seed).uniform(-0.1, 0.1, lattice.offsets.shape)
    return lattice


def gpu_or_skip():
    """The GPU backend must run in CI; elsewhere a machine without Vulkan skips."""
    probe = crusher.Lattice()
    try:
        probe.deform(np.zeros((1, 3)), backend="gpu")
    except ValueError as error:
        if os.environ.get("CI"):
            raise
        pytest.skip(f"no Vulkan device: {error}")


# --- the crusher API -------------------------------------------------------------------------

def test_rest_lattice_leaves_points_where_they_are():
    points = rng_points(1000)
    for basis in ("bezier", "bspline", "linear"):
        out = crusher.Lattice(basis=basis).deform(points)
        np.testing.assert_allclose(out, points, atol=1e-14)


def test_a_rigid_move_of_every_cv_moves_every_point_inside():
    lattice = crusher.Lattice(dims=(3, 5, 4), box_min=(-1, 0, 2), box_max=(1, 3, 5))
    lattice.offsets[...] = (0.25, -0.5, 1.0)
    points = np.random.default_rng(3).uniform((-1, 0, 2), (1, 3, 5), size=(500, 3))
    np.testing.assert_allclose(lattice.deform(points), points + (0.25, -0.5, 1.0), atol=1e-13)


def test_no_points_give_no_points():
    for dtype in (np.float64, np.float32):
        out = crusher.Lattice().deform(np.zeros((0, 3), dtype=dtype))
        assert out.shape == (0, 3) and out.dtype == dtype


def test_a_new_result_holds_exactly_what_out_receives():
    # A new float64 result is written by the kernel into memory never zeroed: every element,
    # inside the box, outside it and in a short last group, is the deformation itself.
    lattice = crusher.Lattice()
    lattice.offsets[...] = np.random.default_rng(5).uniform(-0.2, 0.2, lattice.offsets.shape)
    for n in (1, 3, 4, 5, 4099):
        points = np.random.default_rng(n).uniform(-0.5, 1.5, size=(n, 3))
        out = np.full_like(points, np.nan)
        lattice.deform(points, out=out)
        for _ in range(3):
            np.testing.assert_array_equal(lattice.deform(points), out)


def test_offsets_are_read_where_they_are_edited():
    lattice = crusher.Lattice()
    points = rng_points(10, 0.1, 0.9)
    before = lattice.deform(points)
    lattice.offsets[3, 0, 0] = (0.0, 0.3, 0.0)  # CV (i=3, j=0, k=0) only
    after = lattice.deform(points)
    assert not np.allclose(before, after)
    # Only that CV moved: its weight B3(u)B0(v)B0(w) times its offset.
    u, v, w = points.T
    weight = u ** 3 * (1 - v) ** 3 * (1 - w) ** 3
    np.testing.assert_allclose(after[:, 1] - before[:, 1], 0.3 * weight, atol=1e-14)


def test_float32_in_float32_out_close_to_float64():
    lattice = moved_lattice("bspline")
    points = rng_points(2000)
    exact = lattice.deform(points)
    single = lattice.deform(points.astype(np.float32))
    assert exact.dtype == np.float64 and single.dtype == np.float32
    np.testing.assert_allclose(single, exact, atol=2e-6)


def test_any_layout_deforms_like_a_contiguous_copy():
    lattice = moved_lattice()
    points = rng_points(600)
    contiguous = lattice.deform(points)
    fortran = np.asfortranarray(points)
    strided = np.repeat(points, 2, axis=0)[::2]
    for layout in (fortran, strided):
        np.testing.assert_array_equal(lattice.deform(layout), contiguous)
    # The input is never written.
    before = points.copy()
    lattice.deform(points)
    np.testing.assert_array_equal(points, before)


def test_every_blend_mode_on_the_cpu_agrees_with_exact_where_it_should():
    lattice = moved_lattice()
    points = rng_points(500, 0.0, 1.0)
    exact = lattice.deform(points, blend="exact")
    np.testing.assert_allclose(lattice.deform(points, blend="full64"), exact, atol=1e-13)
    np.testing.assert_allclose(lattice.deform(points, blend="cpu"), exact, atol=1e-13)
    # Every weight kept, but packed as the GPU reads them (UNORM16) and blended in f32.
    top64 = lattice.deform(points, blend="top64")
    np.testing.assert_allclose(top64, exact, atol=5e-5)
    top4 = lattice.deform(points, blend="top4")
    assert np.abs(top4 - exact).max() > 1e-4  # pruning really prunes


def test_weights_are_the_pruned_weights_and_what_they_capture():
    lattice = crusher.Lattice()
    points = rng_points(200, 0.0, 1.0)
    indices, weights, captured = lattice.weights(points, 4)
    assert indices.shape == (200, 4) and weights.shape == (200, 4) and captured.shape == (200,)
    assert indices.min() >= 0 and indices.max() < 64
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-12)
    assert np.all((captured > 0.1) & (captured < 1.0))
    _, _, all_of_them = lattice.weights(points, 64)
    np.testing.assert_allclose(all_of_them, 1.0, atol=1e-12)


def test_load_reads_crusher_json_and_pygem_prm(tmp_path):
    spec = {"dims": [3, 3, 3], "box": {"min": [0, 0, 0], "max": [2, 2, 2]}, "basis": "bspline",
            "cvs": [{"translate": [0.1, 0, 0]}]}
    path = tmp_path / "lattice.json"
    path.write_text(json.dumps(spec))
    lattice = crusher.Lattice.load(path)
    assert lattice.dims == (3, 3, 3) and lattice.bases == ("bspline",) * 3
    np.testing.assert_allclose(lattice.offsets[0, 0, 0], (0.1, 0, 0))
    np.testing.assert_allclose(lattice.box_max, (2, 2, 2))

    prm = crusher.Lattice.load(PYGEM_DATA / "parameters_sphere.prm")
    assert prm.outside == "fixed"

    fitted = tmp_path / "fitted.json"
    fitted.write_text(json.dumps({"dims": [2, 2, 2]}))
    with pytest.raises(ValueError, match="fitted to the points"):
        crusher.Lattice.load(fitted)
    points = rng_points(100)
    loaded = crusher.Lattice.load(fitted, points)
    np.testing.assert_allclose(loaded.box_min, points.min(axis=0), atol=1e-12)


def test_the_gil_is_released_while_deforming():
    lattice = moved_lattice("bspline")
    points = rng_points(2_000_000)
    ticks = [0]
    running = [True]

    def count():
        while running[0]:
            ticks[0] += 1

    counter = threading.Thread(target=count)
    counter.start()
    time.sleep(0.05)
    before = ticks[0]
    started = time.perf_counter()
    lattice.deform(points)
    elapsed = time.perf_counter() - started
    during = ticks[0] - before
    running[0] = False
    counter.join()
    # A thread holding the GIL for the whole call would leave the counter at a handful.
    assert elapsed > 0.01, "too fast to tell"
    assert during > 1000, f"{during} ticks in {elapsed * 1e3:.1f} ms"


def test_the_gpu_matches_the_cpu():
    gpu_or_skip()
    lattice = moved_lattice()
    points = rng_points(3000, 0.0, 1.0)
    cpu = lattice.deform(points)
    for blend in ("exact", "full64"):
        gpu = lattice.deform(points, backend="gpu", blend=blend)
        assert gpu.dtype == np.float64
        np.testing.assert_allclose(gpu, cpu, atol=2e-5)
    np.testing.assert_allclose(lattice.deform(points, backend="gpu", blend="top4"),
                               lattice.deform(points, blend="top4"), atol=2e-5)


# --- bad input: ValueError or OSError with crusher's message, never a crash ---------------------

@pytest.mark.parametrize("points, message", [
    (np.zeros((5, 2)), r"shape \(N, 3\)"),
    (np.zeros(3), r"shape \(N, 3\)"),
    (np.zeros((4, 3), dtype=np.int64), "float32 or float64"),
    (np.array([[0.0, np.nan, 0.0]]), r"points\[0\] is not finite"),
    (np.array([[0.0, 0.0, 0.0], [np.inf, 0.0, 0.0]]), r"points\[1\] is not finite"),
    (np.array([[0.0, 0.0, 0.0], [0.0, 0.0, np.nan]], dtype=np.float32),
     r"points\[1\] is not finite"),
])
def test_bad_points_are_value_errors(points, message):
    with pytest.raises(ValueError, match=message):
        crusher.Lattice().deform(points)


def test_bad_lattices_and_options_name_the_field():
    points = rng_points(4)
    with pytest.raises(ValueError, match="dims"):
        crusher.Lattice(dims=(1, 4, 4)).deform(points)  # a Bezier axis needs two
    with pytest.raises(ValueError, match="basis"):
        crusher.Lattice(basis="nurbs").deform(points)
    with pytest.raises(ValueError, match="outside"):
        crusher.Lattice(outside="wrap").deform(points)
    with pytest.raises(ValueError, match="box"):
        crusher.Lattice(box_min=(0, 0, 0), box_max=(1, -1, 1)).deform(points)
    with pytest.raises(ValueError, match="backend"):
        crusher.Lattice().deform(points, backend="tpu")
    with pytest.raises(ValueError, match="blend mode"):
        crusher.Lattice().deform(points, blend="top99")
    with pytest.raises(ValueError, match="offsets"):
        lattice = crusher.Lattice()
        lattice.offsets = np.zeros((2, 2, 2, 3))
        lattice.deform(points)
    with pytest.raises(ValueError, match="k = 0"):
        crusher.Lattice().weights(points, 0)


def test_missing_and_broken_files(tmp_path):
    with pytest.raises(OSError, match="missing.json"):
        crusher.Lattice.load(tmp_path / "missing.json")
    broken = tmp_path / "broken.prm"
    broken.write_text("[Box info]\nn control points x: 2\n")
    with pytest.raises(ValueError, match="broken.prm"):
        crusher.Lattice.load(broken)
    with pytest.raises(ValueError, match="n control points"):
        FFD([40, 2, 2])(np.zeros((1, 3)))


# --- crusher.pygem.FFD against PyGeM's own deformations ---------------------------------------

@pytest.mark.parametrize("case", sorted(p.stem for p in PYGEM_DATA.glob("*.json")))
def test_pygem_ffd_reproduces_pygem_to_1e12_of_the_box(case):
    data = json.loads((PYGEM_DATA / f"{case}.json").read_text())
    ffd = FFD()
    ffd.read_parameters(str(PYGEM_DATA / f"{case}.prm"))
    points = np.array(data["points"])
    expected = np.array(data["deformed"])
    diagonal = np.linalg.norm(ffd.box_length)
    error = np.abs(ffd(points) - expected).max() / diagonal
    assert error <= 1e-12, f"{case}: {error:.2e} of the box diagonal"
    assert np.abs(expected - points).max() / diagonal > 1e-3  # PyGeM really moved them


def test_pygem_ffd_leaves_points_outside_the_box():
    ffd = FFD([3, 3, 3])
    ffd.array_mu_x[1, 1, 1] = 0.5
    outside = np.array([[1.5, 0.5, 0.5], [-0.1, 0.5, 0.5], [0.5, 0.5, 2.0]])
    np.testing.assert_array_equal(ffd(outside), outside)
    inside = np.array([[0.5, 0.5, 0.5]])
    assert ffd(inside)[0, 0] > 0.5


# --- out=: results into the caller's buffer -----------------------------------------------------

@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("blend", ["exact", "top4"])
def test_out_receives_the_result_and_is_returned(dtype, blend):
    lattice = crusher.Lattice(basis="bspline")
    lattice.offsets[1, 2, 3] = (0.2, -0.1, 0.3)
    points = rng_points(500).astype(dtype)
    out = np.full_like(points, np.nan)
    got = lattice.deform(points, blend=blend, out=out)
    assert got is out
    np.testing.assert_array_equal(out, lattice.deform(points, blend=blend))


@pytest.mark.parametrize("make_out, message", [
    (lambda p: np.zeros((len(p) - 1, 3)), r"out: expected a C-contiguous float64 array of shape"),
    (lambda p: np.zeros(p.shape, dtype=np.float32), "float64"),
    (lambda p: np.zeros((3, len(p))).T, "C-contiguous"),
    (lambda p: p, "out: "),
    (lambda p: np.zeros(p.shape), None),
])
def test_bad_out_is_a_value_error(make_out, message):
    points = rng_points(10)
    out = make_out(points)
    if message is None:
        out.flags.writeable = False
        message = "out: "
    with pytest.raises(ValueError, match=message):
        crusher.Lattice().deform(points, out=out)

