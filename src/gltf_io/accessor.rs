//! Reading glTF accessors from resolved buffers, with every byte range checked.
//!
//! Owns: [`read`], which turns one accessor (dense, sparse, or neither) into its elements as
//! f64 components. Invariants: nothing is read outside a buffer view or its buffer; normalised
//! integers map as glTF 2.0 §3.11 says (unsigned c / max, signed max(c / max, −1)); an error
//! names the accessor by its glTF path (`accessors[3]`) and the field that asked for it.

use gltf::accessor::{DataType, Dimensions};

use super::GltfFile;
use crate::Result;

/// One accessor's elements: `count` elements of `width` components each, row by row.
#[derive(Debug, Clone, PartialEq)]
pub struct Elements {
    /// Components per element (1 for SCALAR, 3 for VEC3, 16 for MAT4).
    pub width: usize,
    /// `count × width` values.
    pub values: Vec<f64>,
}

impl Elements {
    /// The number of elements.
    #[must_use]
    pub fn count(&self) -> usize {
        self.values.len().checked_div(self.width).unwrap_or(0)
    }

    /// Element `i`.
    #[must_use]
    pub fn element(&self, i: usize) -> &[f64] {
        &self.values[i * self.width..(i + 1) * self.width]
    }
}

fn width_of(dimensions: Dimensions) -> usize {
    match dimensions {
        Dimensions::Scalar => 1,
        Dimensions::Vec2 => 2,
        Dimensions::Vec3 => 3,
        Dimensions::Vec4 | Dimensions::Mat2 => 4,
        Dimensions::Mat3 => 9,
        Dimensions::Mat4 => 16,
    }
}

fn size_of(data_type: DataType) -> usize {
    match data_type {
        DataType::I8 | DataType::U8 => 1,
        DataType::I16 | DataType::U16 => 2,
        DataType::U32 | DataType::F32 => 4,
    }
}

/// Component `bytes` (little-endian) as f64, normalised when asked.
fn component(bytes: &[u8], data_type: DataType, normalized: bool) -> f64 {
    let raw = match data_type {
        DataType::I8 => f64::from(bytes[0] as i8),
        DataType::U8 => f64::from(bytes[0]),
        DataType::I16 => f64::from(i16::from_le_bytes([bytes[0], bytes[1]])),
        DataType::U16 => f64::from(u16::from_le_bytes([bytes[0], bytes[1]])),
        DataType::U32 => f64::from(u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]])),
        DataType::F32 => f64::from(f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]])),
    };
    if !normalized {
        return raw;
    }
    match data_type {
        DataType::I8 => (raw / 127.0).max(-1.0),
        DataType::U8 => raw / 255.0,
        DataType::I16 => (raw / 32767.0).max(-1.0),
        DataType::U16 => raw / 65535.0,
        DataType::U32 | DataType::F32 => raw,
    }
}

/// The bytes of buffer view `view`, checked against its buffer.
pub(super) fn view_bytes<'f>(
    file: &'f GltfFile,
    view: &gltf::buffer::View<'_>,
) -> Result<&'f [u8]> {
    let buffer = &file.buffers[view.buffer().index()];
    let (start, length) = (view.offset(), view.length());
    start
        .checked_add(length)
        .and_then(|end| buffer.get(start..end))
        .ok_or_else(|| {
            file.error(
                &format!("bufferViews[{}]", view.index()),
                format!(
                    "bytes {start}..{} run past its buffer's {} bytes",
                    start.saturating_add(length),
                    buffer.len()
                ),
            )
        })
}

/// Reads `count` elements of `width` components from `bytes` at `offset` with `stride`.
#[allow(clippy::too_many_arguments)]
fn read_strided(
    file: &GltfFile,
    path: &str,
    bytes: &[u8],
    offset: usize,
    stride: usize,
    count: usize,
    width: usize,
    data_type: DataType,
    normalized: bool,
    out: &mut Vec<f64>,
) -> Result<()> {
    let size = size_of(data_type);
    let element = size * width;
    if count > 0 {
        let end = stride
            .checked_mul(count - 1)
            .and_then(|s| s.checked_add(offset))
            .and_then(|s| s.checked_add(element));
        if end.is_none_or(|end| end > bytes.len()) {
            return Err(file.error(
                path,
                format!(
                    "{count} elements of {element} bytes (stride {stride}, offset {offset}) run past its buffer view's {} bytes",
                    bytes.len()
                ),
            ));
        }
    }
    out.reserve(count * width);
    for i in 0..count {
        let at = offset + i * stride;
        for c in 0..width {
            let start = at + c * size;
            out.push(component(
                &bytes[start..start + size],
                data_type,
                normalized,
            ));
        }
    }
    Ok(())
}

/// Reads accessor `index` (sparse substitution applied); `field` is the glTF path that
/// referred to it, for errors.
pub fn read(file: &GltfFile, index: usize, field: &str) -> Result<Elements> {
    let accessor = file
        .document
        .accessors()
        .nth(index)
        .ok_or_else(|| file.error(field, format!("accessor {index} does not exist")))?;
    let path = format!("accessors[{index}] (from {field})");
    let width = width_of(accessor.dimensions());
    let (data_type, normalized, count) = (
        accessor.data_type(),
        accessor.normalized(),
        accessor.count(),
    );
    if count.saturating_mul(width) > MAX_VALUES {
        return Err(file.error(
            &path,
            format!("{count} elements of {width}; crusher reads at most {MAX_VALUES} values"),
        ));
    }
    let mut values = Vec::new();
    match accessor.view() {
        Some(view) => {
            let bytes = view_bytes(file, &view)?;
            let stride = view.stride().unwrap_or(size_of(data_type) * width);
            read_strided(
                file,
                &path,
                bytes,
                accessor.offset(),
                stride,
                count,
                width,
                data_type,
                normalized,
                &mut values,
            )?;
        }
        None => values.resize(count * width, 0.0),
    }
    if let Some(sparse) = accessor.sparse() {
        let sparse_path = format!("{path}.sparse");
        let n = sparse.count();
        let indices_view = sparse.indices().view();
        let index_type = match sparse.indices().index_type() {
            gltf::accessor::sparse::IndexType::U8 => DataType::U8,
            gltf::accessor::sparse::IndexType::U16 => DataType::U16,
            gltf::accessor::sparse::IndexType::U32 => DataType::U32,
        };
        let mut targets = Vec::new();
        let bytes = view_bytes(file, &indices_view)?;
        let size = size_of(index_type);
        read_strided(
            file,
            &format!("{sparse_path}.indices"),
            bytes,
            sparse.indices().offset(),
            size,
            n,
            1,
            index_type,
            false,
            &mut targets,
        )?;
        let mut replacements = Vec::new();
        let values_view = sparse.values().view();
        let bytes = view_bytes(file, &values_view)?;
        read_strided(
            file,
            &format!("{sparse_path}.values"),
            bytes,
            sparse.values().offset(),
            size_of(data_type) * width,
            n,
            width,
            data_type,
            normalized,
            &mut replacements,
        )?;
        for (k, &target) in targets.iter().enumerate() {
            let target = target as usize;
            if target >= count {
                return Err(file.error(
                    &format!("{sparse_path}.indices"),
                    format!("index {target} is past the accessor's {count} elements"),
                ));
            }
            values[target * width..(target + 1) * width]
                .copy_from_slice(&replacements[k * width..(k + 1) * width]);
        }
    }
    Ok(Elements { width, values })
}

/// The most components one accessor may have (a guard against a count that would allocate
/// gigabytes before a range check could fail).
pub const MAX_VALUES: usize = 1 << 26;
