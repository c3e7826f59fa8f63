//! `crusher._crusher`: the extension module behind the `crusher` Python package.
//!
//! A thin layer over the crusher library: it turns Python values and numpy arrays into
//! crusher's lattice and palette (with crusher's own checks and messages), deforms with
//! crusher's deformers while the GIL is released, and hands the results back as numpy arrays.
//! Owns no mathematics of its own.
//!
//! Invariants: float64 points are deformed in f64 (`PreciseDeformer`), float32 points in f32
//! (`FastDeformer`), the GPU in f32 whatever comes in; the result has the input's dtype. A
//! C-contiguous (N, 3) input is read in place; any other layout is copied once. The CPU kernels
//! write into the result array itself (a new one, or the caller's `out`). Every error is
//! a Python exception (`OSError` for files, `ValueError` for everything else) carrying
//! crusher's message; nothing panics into the interpreter.

use std::mem::MaybeUninit;
use std::sync::{Arc, Mutex};

use glam::{DQuat, DVec3};
use numpy::ndarray::{Array2, ArrayView2};
use numpy::{
    Element, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use crusher::ffd::file::{BoxSpec, CvSpec, LatticeFile};
use crusher::ffd::prm::Parameters;
use crusher::ffd::prune::{PruneMode, select};
use crusher::ffd::{
    BlendMode, DeformSettings, FastDeformer, FastPalette, Lattice, NormalMode, Palette,
    PreciseDeformer, PrunedWeights, deform_pruned,
};
use crusher::gpu::{Context, ContextDesc};
use crusher::mesh::SurfaceVertex;

/// crusher's error as the Python exception it is: a file's I/O error is an `OSError`,
/// anything else a `ValueError`, with crusher's message.
fn python_error(error: crusher::Error) -> PyErr {
    match error {
        crusher::Error::Io { .. } => PyOSError::new_err(error.to_string()),
        other => PyValueError::new_err(other.to_string()),
    }
}

fn invalid(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// A lattice posed by its CVs: what `crusher.Lattice` hands to the deformers.
#[pyclass(frozen, module = "crusher._crusher")]
struct NativeLattice {
    lattice: Lattice,
    palette: Palette,
}

/// The (N, 3) points of a numpy array, in place where it is C-contiguous, else copied once.
enum Points<'a, T> {
    Borrowed(&'a [[T; 3]]),
    Copied(Vec<[T; 3]>),
}

impl<T: Element + Copy + bytemuck::Pod> Points<'_, T> {
    fn slice(&self) -> &[[T; 3]] {
        match self {
            Points::Borrowed(points) => points,
            Points::Copied(points) => points,
        }
    }
}

fn points_of<'a, T: Element + Copy + bytemuck::Pod>(
    array: &'a PyReadonlyArray2<'_, T>,
) -> PyResult<Points<'a, T>> {
    let shape = array.shape();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(invalid(format!(
            "points: expected an array of shape (N, 3), got {shape:?}"
        )));
    }
    // `as_slice` takes Fortran order too; only C order is (N, 3) rows in memory.
    if let (true, Ok(flat)) = (array.is_c_contiguous(), array.as_slice()) {
        return bytemuck::try_cast_slice(flat)
            .map(Points::Borrowed)
            .map_err(|e| invalid(format!("points: {e}")));
    }
    let view: ArrayView2<'_, T> = array.as_array();
    Ok(Points::Copied(
        view.rows()
            .into_iter()
            .map(|r| [r[0], r[1], r[2]])
            .collect(),
    ))
}

/// The first point of `points` that is not finite, named for the error.
fn non_finite<T: Copy + Into<f64>>(points: &[[T; 3]]) -> Option<PyErr> {
    points
        .iter()
        .position(|p| !p.iter().all(|&c| c.into().is_finite()))
        .map(|k| {
            invalid(format!(
                "points[{k}] is not finite: {:?}",
                points[k].map(Into::into)
            ))
        })
}

/// Where a result of `n` points goes: the caller's `out` (checked: `dtype` as the points, shape
/// (n, 3), C order; [`write_result`] checks it is writable and shares no memory with them), or a
/// new array of zeros, which the allocator hands out lazily, so nothing passes over it first.
fn result_array<'py, T: Element>(
    py: Python<'py>,
    n: usize,
    out: Option<&Bound<'py, PyAny>>,
    dtype: &str,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let Some(out) = out else {
        return Ok(PyArray2::<T>::zeros(py, [n, 3], false));
    };
    let expected =
        || format!("out: expected a C-contiguous {dtype} array of shape ({n}, 3), like points");
    let array = out.cast::<PyArray2<T>>().map_err(|_| invalid(expected()))?;
    if array.shape() != [n, 3] || !array.is_c_contiguous() {
        return Err(invalid(format!(
            "{}, got shape {:?}",
            expected(),
            array.shape()
        )));
    }
    Ok(array.clone())
}

/// `points` deformed by `deform` into `result`, with the GIL released: the kernel writes
/// straight into numpy's memory, and a failure names the first non-finite input point if there
/// is one (the kernels check their output, so the input needs no pass of its own).
fn write_result<T>(
    py: Python<'_>,
    points: &[[T; 3]],
    result: &Bound<'_, PyArray2<T>>,
    deform: impl FnOnce(&[[T; 3]], &mut [[T; 3]]) -> crusher::Result<()> + Send,
) -> PyResult<()>
where
    T: Element + bytemuck::Pod + Into<f64> + Send + Sync,
{
    // numpy's borrow checking refuses an `out` that is read-only or overlaps `points`.
    let mut writable = result
        .try_readwrite()
        .map_err(|e| invalid(format!("out: {e}")))?;
    let flat = writable
        .as_slice_mut()
        .map_err(|e| invalid(format!("out: {e}")))?;
    let out: &mut [[T; 3]] = bytemuck::cast_slice_mut(flat);
    py.detach(|| deform(points, out))
        .map_err(|e| non_finite(points).unwrap_or_else(|| python_error(e)))
}

/// `points` deformed in f64 into a new array that is never zeroed: the kernel writes every
/// element, so a fresh result costs no pass over its memory of its own (zeroing 24 MB for a
/// million points took about a quarter of a call), with the GIL released.
fn deformed_f64<'py>(
    py: Python<'py>,
    points: &[[f64; 3]],
    deformer: &PreciseDeformer,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = points.len();
    // SAFETY: nothing reads the new array's elements before `deform_points_uninit` has written
    // every one (it does whenever the lengths agree, as here, error or not), and on an error
    // the array is dropped unread.
    let result = unsafe { PyArray2::<f64>::new(py, [n, 3], false) };
    let out: &mut [MaybeUninit<[f64; 3]>] = if n == 0 {
        &mut []
    } else {
        // SAFETY: a new C-order (n, 3) float64 array is n rows of three f64s at `data()`,
        // owned by `result`, which outlives this borrow, and nothing else refers to it yet.
        unsafe { std::slice::from_raw_parts_mut(result.data().cast(), n) }
    };
    py.detach(|| deformer.deform_points_uninit(points, out))
        .map_err(|e| non_finite(points).unwrap_or_else(|| python_error(e)))?;
    Ok(result)
}

/// One Vulkan device for the process, opened on the first GPU call.
fn gpu() -> PyResult<Arc<Context>> {
    static GPU: Mutex<Option<Arc<Context>>> = Mutex::new(None);
    let mut held = GPU
        .lock()
        .map_err(|_| invalid("an earlier GPU call failed while it held the device"))?;
    if let Some(ctx) = held.as_ref() {
        return Ok(ctx.clone());
    }
    let desc = ContextDesc::from_env(false, None).map_err(python_error)?;
    let ctx = Context::new(&desc).map_err(python_error)?;
    *held = Some(ctx.clone());
    Ok(ctx)
}

impl NativeLattice {
    /// Top-K on the CPU: pruned and packed as the GPU blends them, so both backends agree.
    fn deform_pruned(
        &self,
        points: &[[f32; 3]],
        blend: BlendMode,
    ) -> crusher::Result<Vec<[f32; 3]>> {
        let BlendMode::Top { k, mode } = blend else {
            return Err(crusher::Error::Invalid(format!(
                "{blend} is not a pruned mode"
            )));
        };
        let exact: Vec<DVec3> = points
            .iter()
            .map(|p| DVec3::from(p.map(f64::from)))
            .collect();
        let mut pruned = PrunedWeights::new(&self.lattice, &exact, k, mode)?;
        pruned.pack(self.lattice.cv_count());
        let palette = FastPalette::new(&self.lattice, &self.palette)?;
        let rest: Vec<SurfaceVertex> = points
            .iter()
            .map(|&position| SurfaceVertex {
                position,
                normal: [0.0, 0.0, 1.0],
            })
            .collect();
        let mut out = rest.clone();
        deform_pruned(&palette, &pruned, &rest, NormalMode::Rest, &mut out)?;
        Ok(out.iter().map(|v| v.position).collect())
    }

    /// `points` deformed by the GPU blend path and read back (f32).
    fn deform_gpu(&self, points: &[[f32; 3]], blend: BlendMode) -> crusher::Result<Vec<f32>> {
        if blend == BlendMode::Cpu {
            return Err(crusher::Error::Invalid(
                "blend=\"cpu\" deforms on the CPU: use backend=\"cpu\"".into(),
            ));
        }
        let settings = DeformSettings {
            blend,
            normals: NormalMode::Rest,
            capture: true,
            ..DeformSettings::default()
        };
        settings.check()?;
        let ctx = gpu().map_err(|e| crusher::Error::Invalid(e.to_string()))?;
        let vertices: Vec<SurfaceVertex> = points
            .iter()
            .map(|&position| SurfaceVertex {
                position,
                normal: [0.0, 0.0, 1.0],
            })
            .collect();
        let mesh = crusher::mesh::generate::point_cloud(&vertices);
        let captured =
            crusher::render::capture_deformed(&ctx, &mesh, &self.lattice, &self.palette, settings)?;
        Ok(captured.iter().flat_map(|v| v.position).collect())
    }
}

#[pymethods]
impl NativeLattice {
    /// A lattice from its parts, checked by crusher: `dims` (CVs per axis), the box `box_min`
    /// ..`box_max` in the frame rotated by the quaternion `rotation` (x, y, z, w), one basis
    /// name per axis, `strength`, the `outside` rule, and per CV (in crusher's order, x fastest)
    /// `translate` (N, 3), `rotate` (N, 4 quaternions) and `scale` (N, 3).
    #[new]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (dims, box_min, box_max, rotation, bases, strength, outside, translate, rotate, scale))]
    fn new(
        dims: [usize; 3],
        box_min: [f64; 3],
        box_max: [f64; 3],
        rotation: [f64; 4],
        bases: [String; 3],
        strength: f64,
        outside: &str,
        translate: PyReadonlyArray2<'_, f64>,
        rotate: PyReadonlyArray2<'_, f64>,
        scale: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Self> {
        let count = dims.iter().product::<usize>();
        for (name, array, width) in [
            ("offsets", &translate, 3),
            ("rotations", &rotate, 4),
            ("scales", &scale, 3),
        ] {
            if array.shape() != [count, width] {
                return Err(invalid(format!(
                    "lattice: `{name}`: {count} CVs of {width} values each, got shape {:?}",
                    array.shape()
                )));
            }
        }
        let (translate, rotate, scale) =
            (translate.as_array(), rotate.as_array(), scale.as_array());
        let cvs = (0..count)
            .map(|i| CvSpec {
                translate: Some([translate[[i, 0]], translate[[i, 1]], translate[[i, 2]]]),
                rotate: Some([
                    rotate[[i, 0]],
                    rotate[[i, 1]],
                    rotate[[i, 2]],
                    rotate[[i, 3]],
                ]),
                scale: Some([scale[[i, 0]], scale[[i, 1]], scale[[i, 2]]]),
            })
            .collect();
        let file = LatticeFile {
            dims: Some(dims),
            bounds: Some(BoxSpec {
                min: box_min,
                max: box_max,
                rotate: Some(rotation),
            }),
            outside: Some(named(serde_json::json!(outside), "outside")?),
            basis: Some(named(serde_json::json!(bases), "basis")?),
            strength: Some(strength),
            cvs,
            ..LatticeFile::default()
        };
        let (lattice, palette) = file.resolve("lattice", &[]).map_err(python_error)?;
        Ok(Self { lattice, palette })
    }

    /// `points` (N, 3) deformed by `blend` on `backend`, as a new array of the input's dtype,
    /// or written into `out` (the same dtype and shape, C order, not sharing memory with
    /// `points`) and returned, so a loop can reuse one buffer.
    #[pyo3(signature = (points, backend = "cpu", blend = "exact", out = None))]
    fn deform<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        backend: &str,
        blend: &str,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let blend = BlendMode::parse(blend).map_err(python_error)?;
        let gpu = match backend {
            "cpu" => false,
            "gpu" => true,
            other => {
                return Err(invalid(format!(
                    "backend `{other}`: use \"cpu\" or \"gpu\""
                )));
            }
        };
        if blend == BlendMode::Joints {
            return Err(invalid(
                "blend \"joints\" deforms a skeleton's joints; a lattice alone has none",
            ));
        }
        if let Ok(array) = points.cast::<PyArray2<f64>>() {
            let array = array.readonly();
            let points = points_of(&array)?;
            let points = points.slice();
            if !gpu && !blend.is_pruned() && out.is_none() {
                let deformer =
                    PreciseDeformer::new(&self.lattice, &self.palette).map_err(python_error)?;
                return Ok(deformed_f64(py, points, &deformer)?.into_any());
            }
            let result = result_array::<f64>(py, points.len(), out, "float64")?;
            if !gpu && !blend.is_pruned() {
                let deformer =
                    PreciseDeformer::new(&self.lattice, &self.palette).map_err(python_error)?;
                write_result(py, points, &result, |points, out| {
                    deformer.deform_points(points, out)
                })?;
            } else {
                if let Some(e) = non_finite(points) {
                    return Err(e);
                }
                write_result(py, points, &result, |points, out| {
                    // The GPU and the pruned weights blend in f32.
                    let single: Vec<[f32; 3]> =
                        points.iter().map(|p| p.map(|c| c as f32)).collect();
                    let moved = if gpu {
                        self.deform_gpu(&single, blend)?
                    } else {
                        self.deform_pruned(&single, blend)?.concat()
                    };
                    for (o, m) in out.iter_mut().zip(moved.chunks_exact(3)) {
                        *o = [m[0], m[1], m[2]].map(f64::from);
                    }
                    Ok(())
                })?;
            }
            return Ok(result.into_any());
        }
        if let Ok(array) = points.cast::<PyArray2<f32>>() {
            let array = array.readonly();
            let points = points_of(&array)?;
            let points = points.slice();
            let result = result_array::<f32>(py, points.len(), out, "float32")?;
            if !gpu && !blend.is_pruned() {
                let deformer =
                    FastDeformer::new(&self.lattice, &self.palette).map_err(python_error)?;
                write_result(py, points, &result, |points, out| {
                    deformer.deform_points(points, out)
                })?;
            } else {
                if let Some(e) = non_finite(points) {
                    return Err(e);
                }
                write_result(py, points, &result, |points, out| {
                    let moved = if gpu {
                        self.deform_gpu(points, blend)?
                    } else {
                        self.deform_pruned(points, blend)?.concat()
                    };
                    bytemuck::cast_slice_mut(out).copy_from_slice(&moved);
                    Ok(())
                })?;
            }
            return Ok(result.into_any());
        }
        Err(invalid(describe_bad_points(points)))
    }

    /// The median seconds of `repeats` deformations of `points` by the CPU kernel alone (after
    /// one warm-up), into one output allocated before, with the GIL released: the kernel's own
    /// cost, for `benches/pygem_peer.py` to set a call from Python against.
    #[pyo3(signature = (points, repeats = 5))]
    fn kernel_seconds(
        &self,
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        repeats: usize,
    ) -> PyResult<f64> {
        let points = points_of(&points)?;
        let points = points.slice();
        let deformer = PreciseDeformer::new(&self.lattice, &self.palette).map_err(python_error)?;
        let mut out = vec![[0.0f64; 3]; points.len()];
        py.detach(|| {
            deformer.deform_points(points, &mut out)?;
            let mut times: Vec<f64> = (0..repeats.max(1))
                .map(|_| {
                    let started = std::time::Instant::now();
                    deformer
                        .deform_points(points, &mut out)
                        .map(|()| started.elapsed().as_secs_f64())
                })
                .collect::<crusher::Result<_>>()?;
            times.sort_by(f64::total_cmp);
            Ok(times[times.len() / 2])
        })
        .map_err(python_error)
    }

    /// The `k` largest weights of every point: (indices (N, k) int64, weights (N, k) renormalised
    /// to sum to one, captured (N,): the share of the full weight the `k` kept).
    fn weights<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
        k: usize,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let cvs = self.lattice.cv_count();
        if k == 0 || k > cvs {
            return Err(invalid(format!(
                "k = {k}: keep from 1 to {cvs} weights (the lattice's CVs)"
            )));
        }
        let points = points_of(&points)?;
        let points = points.slice();
        if let Some(e) = non_finite(points) {
            return Err(e);
        }
        let lattice = &self.lattice;
        let rows: Vec<(Vec<u16>, Vec<f64>, f64)> = py.detach(|| {
            points
                .par_iter()
                .map_init(
                    || vec![0.0; cvs],
                    |full, p| {
                        lattice.weights(DVec3::from(*p), full);
                        let s = select(full, k, PruneMode::Renormalized);
                        (s.indices, s.weights, s.captured)
                    },
                )
                .collect()
        });
        let n = rows.len();
        let mut indices = Array2::<i64>::zeros((n, k));
        let mut weights = Array2::<f64>::zeros((n, k));
        let mut captured = Vec::with_capacity(n);
        for (v, (i, w, c)) in rows.into_iter().enumerate() {
            for slot in 0..k {
                indices[[v, slot]] = i64::from(i[slot]);
                weights[[v, slot]] = w[slot];
            }
            captured.push(c);
        }
        Ok((
            PyArray2::from_owned_array(py, indices).into_any(),
            PyArray2::from_owned_array(py, weights).into_any(),
            PyArray1::from_vec(py, captured).into_any(),
        ))
    }

    /// The lattice as crusher resolved it (for `crusher.Lattice`): dims, box_min, box_max,
    /// rotation, bases, strength, outside, and the CVs' offsets, rotations and scales.
    fn describe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let lattice = &self.lattice;
        let out = PyDict::new(py);
        out.set_item("dims", lattice.dims)?;
        out.set_item("box_min", lattice.min.to_array())?;
        out.set_item("box_max", (lattice.min + lattice.extent).to_array())?;
        out.set_item("rotation", lattice.rotation.to_array())?;
        out.set_item("bases", lattice.bases.map(|b| b.name()))?;
        out.set_item("strength", lattice.strength)?;
        let outside = serde_json::to_value(lattice.outside)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        out.set_item("outside", outside)?;
        let transforms = &self.palette.transforms;
        let flat = |f: &dyn Fn(&crusher::ffd::CvTransform) -> Vec<f64>| -> Vec<f64> {
            transforms.iter().flat_map(f).collect()
        };
        let offsets = flat(&|t| t.translate.to_array().to_vec());
        let rotations = flat(&|t| t.rotate.to_array().to_vec());
        let scales = flat(&|t| t.scale.to_array().to_vec());
        let n = transforms.len();
        out.set_item("offsets", PyArray1::from_vec(py, offsets).reshape([n, 3])?)?;
        out.set_item(
            "rotations",
            PyArray1::from_vec(py, rotations).reshape([n, 4])?,
        )?;
        out.set_item("scales", PyArray1::from_vec(py, scales).reshape([n, 3])?)?;
        Ok(out)
    }
}

/// A lattice field given by name from Python (a basis, an outside rule), read the way a
/// lattice file reads it.
fn named<T: serde::de::DeserializeOwned>(value: serde_json::Value, field: &str) -> PyResult<T> {
    serde_json::from_value(value).map_err(|e| invalid(format!("lattice: `{field}`: {e}")))
}

/// Why `points` is not an (N, 3) float32 or float64 array, for the error.
fn describe_bad_points(points: &Bound<'_, PyAny>) -> String {
    let dtype = points
        .getattr("dtype")
        .map(|d| d.to_string())
        .unwrap_or_else(|_| points.get_type().to_string());
    let shape = points
        .getattr("shape")
        .map(|s| s.to_string())
        .unwrap_or_else(|_| "no shape".into());
    format!(
        "points: expected a float32 or float64 numpy array of shape (N, 3), got {dtype} with shape {shape}"
    )
}

/// A crusher lattice file (JSON, or PyGeM's `.prm`) resolved: with `points` when its box is
/// fitted to the points it deforms.
#[pyfunction]
#[pyo3(signature = (path, points = None))]
fn load_lattice(path: &str, points: Option<PyReadonlyArray2<'_, f64>>) -> PyResult<NativeLattice> {
    let file = LatticeFile::load(std::path::Path::new(path)).map_err(python_error)?;
    let fitted: Vec<DVec3> = match &points {
        Some(points) => points_of(points)?
            .slice()
            .iter()
            .map(|p| DVec3::from(*p))
            .collect(),
        None if file.bounds.is_none() && file.preset.is_none() => {
            return Err(invalid(format!(
                "{path}: the lattice has no `box`: it is fitted to the points it deforms, so pass them (Lattice.load(path, points))"
            )));
        }
        None => Vec::new(),
    };
    let (lattice, palette) = file.resolve(path, &fitted).map_err(python_error)?;
    Ok(NativeLattice { lattice, palette })
}

/// PyGeM's parameters (`n_control_points`, `box_length`, `box_origin`, `rot_angle`,
/// `array_mu_x/y/z`) as the crusher lattice that deforms exactly as PyGeM's `FFD` does.
#[pyfunction]
fn pygem_lattice(
    n_control_points: [usize; 3],
    box_length: [f64; 3],
    box_origin: [f64; 3],
    rot_angle: [f64; 3],
    mu_x: PyReadonlyArray3<'_, f64>,
    mu_y: PyReadonlyArray3<'_, f64>,
    mu_z: PyReadonlyArray3<'_, f64>,
) -> PyResult<NativeLattice> {
    let [nx, ny, nz] = n_control_points;
    let mut mu = vec![DVec3::ZERO; nx * ny * nz];
    for (axis, (name, array)) in [
        ("array_mu_x", mu_x),
        ("array_mu_y", mu_y),
        ("array_mu_z", mu_z),
    ]
    .into_iter()
    .enumerate()
    {
        if array.shape() != [nx, ny, nz] {
            return Err(invalid(format!(
                "FFD: `{name}` has shape {:?}, but n_control_points is {n_control_points:?}",
                array.shape()
            )));
        }
        let view = array.as_array();
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    mu[i + nx * (j + ny * k)][axis] = view[[i, j, k]];
                }
            }
        }
    }
    let parameters = Parameters {
        counts: n_control_points,
        lengths: DVec3::from(box_length),
        origin: DVec3::from(box_origin),
        angles: DVec3::from(rot_angle),
        mu,
    };
    let (lattice, palette) = parameters
        .lattice_file("FFD")
        .and_then(|file| file.resolve("FFD", &[]))
        .map_err(python_error)?;
    Ok(NativeLattice { lattice, palette })
}

/// A PyGeM `.prm` file's parameters, as PyGeM's `FFD.read_parameters` fills them:
/// (n_control_points, box_length, box_origin, rot_angle, mu) with mu of shape (nx, ny, nz, 3).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn read_prm<'py>(
    py: Python<'py>,
    path: &str,
) -> PyResult<([usize; 3], [f64; 3], [f64; 3], [f64; 3], Bound<'py, PyAny>)> {
    let text =
        std::fs::read_to_string(path).map_err(|e| PyOSError::new_err(format!("{path}: {e}")))?;
    let p = Parameters::parse(path, &text).map_err(python_error)?;
    let [nx, ny, nz] = p.counts;
    let mut mu = Vec::with_capacity(nx * ny * nz * 3);
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                mu.extend_from_slice(&p.mu[i + nx * (j + ny * k)].to_array());
            }
        }
    }
    let mu = PyArray1::from_vec(py, mu)
        .reshape([nx, ny, nz, 3])?
        .into_any();
    Ok((
        p.counts,
        p.lengths.to_array(),
        p.origin.to_array(),
        p.angles.to_array(),
        mu,
    ))
}

/// PyGeM's rotation matrix R = Rx(θx)·Ry(θy)·Rz(θz) for angles in degrees, as crusher forms it.
#[pyfunction]
fn pygem_rotation(rot_angle: [f64; 3]) -> [[f64; 3]; 3] {
    let q = DQuat::from_rotation_x(rot_angle[0].to_radians())
        * DQuat::from_rotation_y(rot_angle[1].to_radians())
        * DQuat::from_rotation_z(rot_angle[2].to_radians());
    let m = glam::DMat3::from_quat(q);
    // Rows, as numpy reads a nested list.
    [
        m.row(0).to_array(),
        m.row(1).to_array(),
        m.row(2).to_array(),
    ]
}

#[pymodule]
fn _crusher(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<NativeLattice>()?;
    m.add_function(wrap_pyfunction!(load_lattice, m)?)?;
    m.add_function(wrap_pyfunction!(pygem_lattice, m)?)?;
    m.add_function(wrap_pyfunction!(read_prm, m)?)?;
    m.add_function(wrap_pyfunction!(pygem_rotation, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
