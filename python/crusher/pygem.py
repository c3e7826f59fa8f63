"""A drop-in for PyGeM's ``FFD`` (``from pygem import FFD``) on crusher's kernels.

Changing ``from pygem import FFD`` to ``from crusher.pygem import FFD`` moves a PyGeM script to
crusher: the same attributes (``n_control_points``, ``box_length``, ``box_origin``,
``rot_angle``, ``array_mu_x/y/z``, ``conversion_unit``), the same methods
(``read_parameters``, ``write_parameters``, ``reset_weights``, ``reflect``,
``control_points``, ``__call__``) with the same semantics: a Bezier lattice of
``n_control_points`` over the rotated box, displacements ``mu`` in units of the box's lengths,
points outside the box left where they are. ``__call__`` deforms float64 points with crusher's
f64 kernel (the same result as PyGeM's to about 1e-15 of the box), float32 points with its f32
one; parameter files are read by crusher's ``.prm`` reader.

Where crusher differs: a box takes 1 to 16 control points per axis (a Bezier axis of degree at
most 15) and a non-zero length on every axis; other files are refused with a ``ValueError``
naming the field. ``T`` (PyGeM's unit-cube map, an internal) is not provided.

The parameter-file writer, ``reflect``, ``control_points``, ``position_vertices`` and
``__str__`` follow PyGeM's ``pygem/ffd.py`` (https://github.com/mathLab/PyGeM, MIT License,
Copyright (c) 2016-2023 PyGeM contributors), so their output is byte for byte PyGeM's.
"""

import copy
import os

import numpy as np

from . import _crusher

__all__ = ["FFD"]


class FFD:
    """Free Form Deformation of points by a Bezier lattice, with PyGeM's interface.

    :param list n_control_points: control points in the x, y and z directions (default
        [2, 2, 2]).
    """

    reference_frame = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])

    def __init__(self, n_control_points=None):
        self.conversion_unit = 1.0
        self.box_length = np.array([1.0, 1.0, 1.0])
        self.box_origin = np.array([0.0, 0.0, 0.0])
        self.rot_angle = np.array([0.0, 0.0, 0.0])
        self.array_mu_x = None
        self.array_mu_y = None
        self.array_mu_z = None
        if n_control_points is None:
            n_control_points = [2, 2, 2]
        self.n_control_points = n_control_points

    @property
    def n_control_points(self):
        """The number of control points in the x, y and z directions."""
        return self._n_control_points

    @n_control_points.setter
    def n_control_points(self, npts):
        self._n_control_points = np.array(npts)
        self.array_mu_x = np.zeros(self.n_control_points)
        self.array_mu_y = np.zeros(self.n_control_points)
        self.array_mu_z = np.zeros(self.n_control_points)

    @property
    def rotation_matrix(self):
        """R = Rx(rot_angle x) Ry(rot_angle y) Rz(rot_angle z), angles in degrees."""
        return np.array(_crusher.pygem_rotation([float(a) for a in self.rot_angle]))

    @property
    def position_vertices(self):
        """The origin of the box and the ends of its three edges from there."""
        return self.box_origin + np.vstack([
            np.zeros((1, 3)),
            self.rotation_matrix.dot(np.diag(self.box_length)).T
        ])

    @property
    def psi(self):
        """The map from the physical domain (relative to the origin) to the unit cube."""
        inverse = np.linalg.inv(self.rotation_matrix.dot(np.diag(self.box_length)))
        return lambda points: np.asarray(points).dot(inverse.T)

    @property
    def inverse_psi(self):
        """The map from the unit cube to the physical domain (relative to the origin)."""
        forward = self.rotation_matrix.dot(np.diag(self.box_length))
        return lambda points: np.asarray(points).dot(forward.T)

    def reset_weights(self):
        """Sets every displacement to zero."""
        self.array_mu_x.fill(0.0)
        self.array_mu_y.fill(0.0)
        self.array_mu_z.fill(0.0)

    def _lattice(self):
        mu = [np.asarray(m, dtype=np.float64) for m in
              (self.array_mu_x, self.array_mu_y, self.array_mu_z)]
        return _crusher.pygem_lattice(
            [int(n) for n in self.n_control_points], [float(v) for v in self.box_length],
            [float(v) for v in self.box_origin], [float(v) for v in self.rot_angle], *mu)

    def __call__(self, src_pts):
        """``src_pts`` (N, 3) deformed; points outside the box are returned where they were.

        float64 (and any non-float) input is deformed in float64, float32 input in float32.
        """
        points = np.asarray(src_pts)
        if points.dtype != np.float32:
            points = points.astype(np.float64, copy=False)
        return self._lattice().deform(points, "cpu", "exact")

    def read_parameters(self, filename='parameters.prm'):
        """Reads a parameters file; a file that does not exist is written with the current
        (default) parameters instead, as PyGeM does."""
        if not isinstance(filename, str):
            raise TypeError("filename must be a string")
        if not os.path.isfile(filename):
            self.write_parameters(filename)
            return
        counts, length, origin, angles, mu = _crusher.read_prm(filename)
        self._n_control_points = np.array(counts)
        self.box_length = np.array(length)
        self.box_origin = np.array(origin)
        self.rot_angle = np.array(angles)
        self.array_mu_x = np.ascontiguousarray(mu[..., 0])
        self.array_mu_y = np.ascontiguousarray(mu[..., 1])
        self.array_mu_z = np.ascontiguousarray(mu[..., 2])

    def write_parameters(self, filename='parameters.prm'):
        """Writes the parameters to ``filename`` in PyGeM's format."""
        if not isinstance(filename, str):
            raise TypeError("filename must be a string")

        output_string = ""
        output_string += '\n[Box info]\n'
        output_string += '# This section collects all the properties of the'
        output_string += ' FFD bounding box.\n'

        output_string += '\n# n control points indicates the number of control'
        output_string += ' points in each direction (x, y, z).\n'
        output_string += '# For example, to create a 2 x 3 x 2 grid, use the'
        output_string += ' following: n control points: 2, 3, 2\n'
        output_string += 'n control points x: ' + str(
            self.n_control_points[0]) + '\n'
        output_string += 'n control points y: ' + str(
            self.n_control_points[1]) + '\n'
        output_string += 'n control points z: ' + str(
            self.n_control_points[2]) + '\n'

        output_string += '\n# box length indicates the length of the FFD '
        output_string += 'bounding box along the three canonical directions '
        output_string += '(x, y, z).\n'

        output_string += '# It uses the local coordinate system.\n'
        output_string += '# For example to create a 2 x 1.5 x 3 meters box '
        output_string += 'use the following: box length: 2.0, 1.5, 3.0\n'

        output_string += 'box length x: ' + str(self.box_length[0]) + '\n'
        output_string += 'box length y: ' + str(self.box_length[1]) + '\n'
        output_string += 'box length z: ' + str(self.box_length[2]) + '\n'

        output_string += '\n# box origin indicates the x, y, and z coordinates '
        output_string += 'of the origin of the FFD bounding box. That is '
        output_string += 'center of\n'

        output_string += '# rotation of the bounding box. It corresponds to '
        output_string += 'the point coordinates with position [0][0][0].\n'

        output_string += '# See section "Parameters weights" for more '
        output_string += 'details.\n'
        output_string += '# For example, if the origin is equal to 0., 0., 0., '
        output_string += 'use the following: box origin: 0., 0., 0.\n'

        output_string += 'box origin x: ' + str(self.box_origin[0]) + '\n'
        output_string += 'box origin y: ' + str(self.box_origin[1]) + '\n'
        output_string += 'box origin z: ' + str(self.box_origin[2]) + '\n'

        output_string += '\n# rotation angle indicates the rotation angle '
        output_string += 'around the x, y, and z axis of the FFD bounding box '
        output_string += 'in degrees.\n'

        output_string += '# The rotation is done with respect to the box '
        output_string += 'origin.\n'
        output_string += '# For example, to rotate the box by 2 deg along '
        output_string += 'the z '
        output_string += 'direction, use the following: rotation angle: '
        output_string += '0., 0., 2.\n'

        output_string += 'rotation angle x: ' + str(self.rot_angle[0]) + '\n'
        output_string += 'rotation angle y: ' + str(self.rot_angle[1]) + '\n'
        output_string += 'rotation angle z: ' + str(self.rot_angle[2]) + '\n'

        output_string += '\n\n[Parameters weights]\n'
        output_string += '# This section describes the weights of the FFD '
        output_string += 'control points.\n'

        output_string += '# We adopt the following convention:\n'
        output_string += '# For example with a 2x2x2 grid of control points we '
        output_string += 'have to fill a 2x2x2 matrix of weights.\n'

        output_string += '# If a weight is equal to zero you can discard the '
        output_string += 'line since the default is zero.\n'

        output_string += '#\n'
        output_string += '# | x index | y index | z index | weight |\n'
        output_string += '#  --------------------------------------\n'
        output_string += '# |    0    |    0    |    0    |  1.0   |\n'
        output_string += '# |    0    |    1    |    1    |  0.0   | --> you '
        output_string += 'can erase this line without effects\n'
        output_string += '# |    0    |    1    |    0    | -2.1   |\n'
        output_string += '# |    0    |    0    |    1    |  3.4   |\n'

        for axis, mu in (('x', self.array_mu_x), ('y', self.array_mu_y),
                         ('z', self.array_mu_z)):
            output_string += f'\n# parameter {axis} collects the displacements along {axis}, '
            output_string += f'normalized with the box length {axis}.'
            output_string += f'\nparameter {axis}:'
            offset = 1
            for i in range(0, self.n_control_points[0]):
                for j in range(0, self.n_control_points[1]):
                    for k in range(0, self.n_control_points[2]):
                        output_string += offset * ' ' + str(i) + '   ' + str(
                            j) + '   ' + str(k) + '   ' + str(mu[i][j][k]) + '\n'
                        offset = 13

        with open(filename, 'w') as f:
            f.write(output_string)

    def __str__(self):
        string = ""
        string += 'conversion_unit = {}\n'.format(self.conversion_unit)
        string += 'n_control_points = {}\n\n'.format(self.n_control_points)
        string += 'box_length = {}\n'.format(self.box_length)
        string += 'box_origin = {}\n'.format(self.box_origin)
        string += 'rot_angle  = {}\n'.format(self.rot_angle)
        string += '\narray_mu_x =\n{}\n'.format(self.array_mu_x)
        string += '\narray_mu_y =\n{}\n'.format(self.array_mu_y)
        string += '\narray_mu_z =\n{}\n'.format(self.array_mu_z)
        string += '\nrotation_matrix = \n{}\n'.format(self.rotation_matrix)
        string += '\nposition_vertices = {}\n'.format(self.position_vertices)
        return string

    def control_points(self, deformed=True):
        """The lattice's control points by row: deformed (default) or at rest."""
        x = np.linspace(0, self.box_length[0], self.n_control_points[0])
        y = np.linspace(0, self.box_length[1], self.n_control_points[1])
        z = np.linspace(0, self.box_length[2], self.n_control_points[2])

        y_coords, x_coords, z_coords = np.meshgrid(y, x, z)

        box_points = np.array(
            [x_coords.ravel(), y_coords.ravel(), z_coords.ravel()])

        if deformed:
            box_points += np.array([
                self.array_mu_x.ravel() * self.box_length[0],
                self.array_mu_y.ravel() * self.box_length[1],
                self.array_mu_z.ravel() * self.box_length[2]
            ])

        n_rows = box_points.shape[1]

        box_points = np.dot(self.rotation_matrix, box_points) + np.transpose(
            np.tile(self.box_origin, (n_rows, 1)))

        return box_points.T

    def reflect(self, axis=0, in_place=True):
        """Reflects the lattice along ``axis`` about the face opposite the origin, doubling
        its control points (2n - 1) and length along it; the face's displacements along
        ``axis`` must be zero."""
        if axis not in (0, 1, 2):
            raise ValueError(
                "The axis has to be 0, 1, or 2. Current value {}.".format(axis))

        if (axis == 0 and np.count_nonzero(self.array_mu_x[-1, :, :]) != 0) or (
                axis == 1 and np.count_nonzero(self.array_mu_y[:, -1, :]) != 0
        ) or (axis == 2 and np.count_nonzero(self.array_mu_z[:, :, -1]) != 0):
            raise RuntimeError(
                "If you want to reflect the FFD bounding box along axis " +
                "{} you can not diplace the control ".format(axis) +
                "points in the symmetry plane along that axis.")

        if in_place is False:
            self = copy.deepcopy(self)

        self.n_control_points[axis] = 2 * self.n_control_points[axis] - 1
        self.box_length[axis] *= 2

        reflection = np.ones(3)
        reflection[axis] = -1

        indeces = [slice(None), slice(None), slice(None)]
        indeces[axis] = slice(1, None)
        indeces = tuple(indeces)

        self.array_mu_x = np.append(self.array_mu_x,
                                    reflection[0] * np.flip(self.array_mu_x, axis)[indeces],
                                    axis=axis)
        self.array_mu_y = np.append(self.array_mu_y,
                                    reflection[1] * np.flip(self.array_mu_y, axis)[indeces],
                                    axis=axis)
        self.array_mu_z = np.append(self.array_mu_z,
                                    reflection[2] * np.flip(self.array_mu_z, axis)[indeces],
                                    axis=axis)
        if in_place is False:
            return self
        return None
