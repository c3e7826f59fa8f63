"""crusher for Python: free-form deformation lattices on numpy arrays.

The lattice of crusher (https://github.com/ — the Rust renderer this package comes from):
any l x m x n control points, the article's Bezier basis or Blender's B-spline, Catmull-Rom,
cardinal and linear bases per axis, a rotated box, a strength and an outside rule. Points are
deformed by crusher's own kernels: in float64 for float64 input, float32 for float32 input,
multi-threaded, with the GIL released; or on a Vulkan GPU (``backend="gpu"``).

``crusher.pygem.FFD`` is a drop-in for PyGeM's ``FFD``.
"""

import os

import numpy as np

from . import _crusher

__all__ = ["Lattice", "__version__"]
__version__ = _crusher.__version__

OUTSIDE_RULES = ("clamp", "extrapolate", "lander", "fixed")


class Lattice:
    """An FFD lattice and the pose of its control points (CVs).

    :param dims: CVs per axis (2..16 on a Bezier axis, 1..64 on a local one).
    :param box_min, box_max: the box's corners in its own frame.
    :param rotation: the frame's rotation, a quaternion (x, y, z, w): world = R * frame.
    :param basis: one basis for every axis or three names, from ``bezier``, ``bspline``,
        ``catmull-rom``, ``cardinal`` and ``linear``.
    :param strength: scales every displacement (Blender's modifier strength).
    :param outside: what points outside the box get: ``clamp`` (the nearest point of the box;
        the local bases' own index clamp), ``extrapolate``, ``lander`` (the original demo's) or
        ``fixed`` (not moved, as PyGeM does).

    ``offsets`` (nx, ny, nz, 3), ``rotations`` (nx, ny, nz, 4) and ``scales`` (nx, ny, nz, 3)
    are writable numpy arrays indexed ``[i, j, k]``: each CV's move in world space, and its
    rotation (quaternion x, y, z, w) and scale about itself. Edit them in place; every call
    reads them as they are then.
    """

    def __init__(self, dims=(4, 4, 4), box_min=(0.0, 0.0, 0.0), box_max=(1.0, 1.0, 1.0),
                 rotation=(0.0, 0.0, 0.0, 1.0), basis="bezier", strength=1.0, outside="clamp"):
        self.dims = tuple(int(n) for n in dims)
        if len(self.dims) != 3:
            raise ValueError(f"lattice: `dims`: three counts, got {dims!r}")
        self.box_min = np.array(box_min, dtype=np.float64)
        self.box_max = np.array(box_max, dtype=np.float64)
        self.rotation = np.array(rotation, dtype=np.float64)
        self.basis = basis
        self.strength = float(strength)
        self.outside = outside
        self.reset()

    def reset(self):
        """Puts every CV back at rest."""
        self.offsets = np.zeros(self.dims + (3,))
        self.rotations = np.zeros(self.dims + (4,))
        self.rotations[..., 3] = 1.0
        self.scales = np.ones(self.dims + (3,))

    @property
    def bases(self):
        """The basis of each axis, three names."""
        if isinstance(self.basis, str):
            return (self.basis,) * 3
        return tuple(self.basis)

    @classmethod
    def load(cls, path, points=None):
        """A lattice from crusher's lattice JSON or PyGeM's ``.prm`` file. A file without a
        ``box`` is fitted to ``points`` (N, 3), which it then needs."""
        if points is not None:
            points = np.ascontiguousarray(points, dtype=np.float64)
        return cls._from_native(_crusher.load_lattice(os.fspath(path), points))

    @classmethod
    def _from_native(cls, native):
        d = native.describe()
        lattice = cls(d["dims"], d["box_min"], d["box_max"], d["rotation"], list(d["bases"]),
                      d["strength"], d["outside"])
        lattice.offsets = _grid(d["offsets"], lattice.dims)
        lattice.rotations = _grid(d["rotations"], lattice.dims)
        lattice.scales = _grid(d["scales"], lattice.dims)
        return lattice

    def _native(self):
        return _crusher.NativeLattice(
            self.dims, _triple(self.box_min, "box_min"), _triple(self.box_max, "box_max"),
            tuple(float(c) for c in self.rotation), list(self.bases), self.strength,
            self.outside, _cv_order(self.offsets, self.dims, 3, "offsets"),
            _cv_order(self.rotations, self.dims, 4, "rotations"),
            _cv_order(self.scales, self.dims, 3, "scales"))

    def deform(self, points, backend="cpu", blend="exact", out=None):
        """``points`` (N, 3) deformed, as a new array of the same dtype (float32 or float64),
        or written into ``out`` (an array of that dtype and shape, C order, sharing no memory
        with ``points``), which is returned: a loop that reuses one buffer allocates nothing.
        After an error, what ``out`` holds is unspecified (as with numpy's own ``out=``).

        :param backend: ``cpu`` (crusher's CPU kernels) or ``gpu`` (its Vulkan blend path, in
            float32).
        :param blend: ``exact`` (every weight, the basis evaluated per point), ``full64``
            (every stored weight), ``topK`` / ``topK-cont`` (the K largest weights, as
            fixed-function vertex blending keeps them; K = 4 or 8 on the GPU).
        """
        if not isinstance(points, np.ndarray):
            points = np.asarray(points, dtype=np.float64)
        return self._native().deform(points, backend, blend, out)

    def weights(self, points, k=4):
        """The ``k`` largest weights of each point: ``(indices, weights, captured)``, with
        ``indices`` (N, k) CV indices (crusher's order: i + nx * (j + ny * k)), ``weights``
        (N, k) renormalised to sum to one, and ``captured`` (N,) the share of each point's
        full weight the ``k`` kept."""
        points = np.ascontiguousarray(points, dtype=np.float64)
        return self._native().weights(points, int(k))

    def __repr__(self):
        return (f"Lattice(dims={self.dims}, box_min={self.box_min.tolist()}, "
                f"box_max={self.box_max.tolist()}, basis={self.basis!r})")


def _triple(values, name):
    values = np.asarray(values, dtype=np.float64).ravel()
    if values.shape != (3,):
        raise ValueError(f"lattice: `{name}`: three numbers, got {values.tolist()}")
    return tuple(float(v) for v in values)


def _cv_order(grid, dims, width, name):
    """(nx, ny, nz, width) indexed [i, j, k] as crusher's CV order (i fastest)."""
    grid = np.asarray(grid, dtype=np.float64)
    if grid.shape != tuple(dims) + (width,):
        raise ValueError(f"lattice: `{name}`: expected shape {tuple(dims) + (width,)}, "
                         f"got {grid.shape}")
    return np.ascontiguousarray(grid.transpose(2, 1, 0, 3).reshape(-1, width))


def _grid(cvs, dims):
    """crusher's CV order back to (nx, ny, nz, width) indexed [i, j, k]."""
    nx, ny, nz = dims
    width = cvs.shape[1]
    return np.ascontiguousarray(cvs.reshape(nz, ny, nx, width).transpose(2, 1, 0, 3))
