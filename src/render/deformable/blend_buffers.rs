//! The per-mode blend data of a [`DeformableMesh`]: the packed top-K weights, and full64's
//! weights as vertex attributes, in a storage buffer, or (lattices past 64 CVs whose vertices
//! have at most 64 weights) as 64 (index, weight) pairs per vertex. Built on first use of a
//! mode; the parent module binds them into descriptor sets.

use ash::vk;

use super::super::shader_interface::{self, ComputeKind, TopFormats, VertexBlend};
use super::{BlendKey, DeformableMesh};
use crate::ffd::blend::Weights;
use crate::ffd::{BlendMode, FullPath};
use crate::gpu::{Buffer, BufferDesc};
use crate::{Error, Result};

/// What one mode's data is before its descriptor set exists.
pub(super) struct BlendBuffers {
    pub(super) blend: VertexBlend,
    pub(super) top: Option<TopFormats>,
    pub(super) attribute_buffers: Vec<Buffer>,
    pub(super) words: Buffer,
    pub(super) compute_kind: ComputeKind,
    pub(super) top_k: usize,
    pub(super) implicit_last: bool,
    pub(super) full_sparse: bool,
}

impl DeformableMesh {
    /// The data `key`'s mode draws with, built now.
    pub(super) fn blend_buffers(&mut self, key: BlendKey) -> Result<BlendBuffers> {
        let evaluated = |blend, compute_kind, words| BlendBuffers {
            blend,
            top: None,
            attribute_buffers: Vec::new(),
            words,
            compute_kind,
            top_k: 4,
            implicit_last: true,
            full_sparse: false,
        };
        Ok(match key.mode.weights() {
            Weights::Pruned { .. } => self.top_buffers(key.mode)?,
            Weights::All => self.full_buffers(key.full_path)?,
            Weights::Evaluated => {
                evaluated(VertexBlend::Exact, ComputeKind::Exact, self.no_words()?)
            }
            // The host writes the deformed surface: nothing to blend, the pre-pass would copy.
            Weights::Host => evaluated(VertexBlend::None, ComputeKind::Copy, self.no_words()?),
        })
    }

    /// Refuses `bytes` of storage for `what` past maxStorageBufferRange.
    pub(super) fn check_storage(&self, bytes: u64, what: &str) -> Result<()> {
        let range = self.ctx.info.limits.max_storage_buffer_range as u64;
        if bytes > range {
            Err(Error::Limit(format!(
                "{what} for {} vertices needs {bytes} bytes, more than maxStorageBufferRange {range}",
                self.vertex_count
            )))
        } else {
            Ok(())
        }
    }

    /// The placeholder storage buffer of modes whose pre-pass reads no weights.
    pub(super) fn no_words(&self) -> Result<Buffer> {
        Buffer::new(
            &self.ctx,
            "no blend words",
            BufferDesc::new_cpu_to_gpu(16, vk::BufferUsageFlags::STORAGE_BUFFER),
        )
    }

    /// Top-K (or joints): the packed indices and weights as two vertex attributes, and as
    /// storage words (K indices then K weights per vertex) for the pre-pass.
    pub(super) fn top_buffers(&mut self, mode: BlendMode) -> Result<BlendBuffers> {
        let k = mode.pruning().map_or(4, |(k, _)| k);
        crate::ffd::blend::check_gpu_top_k(k)?;
        // The pruned weights live in the source (the CPU references read them too).
        let (pruned, packed) = self.source.packed(mode)?.clone();
        let mut words: Vec<u32> = Vec::with_capacity(pruned.vertex_count() * 2 * k);
        for v in 0..pruned.vertex_count() {
            let (indices, weights) = pruned.vertex(v);
            words.extend(indices.iter().map(|&i| i as u32));
            words.extend(weights.iter().map(|w| w.to_bits()));
        }
        self.check_storage(words.len() as u64 * 4, "top-K weights")?;
        let (ctx, vertex) = (&self.ctx, vk::BufferUsageFlags::VERTEX_BUFFER);
        Ok(BlendBuffers {
            blend: if k == 4 {
                VertexBlend::Top4
            } else {
                VertexBlend::Top8
            },
            top: Some(TopFormats {
                indices: packed.index_format,
                weights: packed.weight_format,
            }),
            attribute_buffers: vec![
                Buffer::with_data(ctx, "top-K indices", vertex, &packed.index_bytes)?,
                Buffer::with_data(ctx, "top-K weights", vertex, &packed.weight_bytes)?,
            ],
            words: Buffer::with_data(
                ctx,
                "top-K words",
                vk::BufferUsageFlags::STORAGE_BUFFER,
                &words,
            )?,
            compute_kind: ComputeKind::TopK,
            top_k: k,
            implicit_last: packed.implicit_last,
            full_sparse: false,
        })
    }

    /// full64: every weight per vertex, as 16 vec4 attributes where they fit (and a compact
    /// storage copy for the pre-pass) or in a storage buffer.
    pub(super) fn full_buffers(&self, path: FullPath) -> Result<BlendBuffers> {
        let ctx = &self.ctx;
        let limits = &ctx.info.limits;
        let n = self.source.lattice.cv_count();
        let points = self.source.rest_points();
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let attributes = shader_interface::attribute_count(VertexBlend::FullAttributes)
            + if self.source.rig.is_some() {
                shader_interface::SKIN_ATTRIBUTES
            } else {
                0
            };
        let fits_attributes = n <= 64 && limits.max_vertex_input_attributes >= attributes;
        let use_attributes = match path {
            FullPath::Auto => fits_attributes,
            FullPath::Attributes if fits_attributes => true,
            FullPath::Attributes => {
                return Err(Error::Limit(format!(
                    "full64 as vertex attributes needs at most 64 CVs (this lattice has {n}) and {} vertex attributes (the device has {})",
                    attributes, limits.max_vertex_input_attributes
                )));
            }
            FullPath::Storage => false,
        };
        // A lattice whose every vertex has at most 64 weights (local bases) keeps those 64 with
        // their CV indices when it has more CVs than that: exact, and small at any size.
        let lattice = &self.source.lattice;
        let support: usize = (0..3)
            .map(|a| {
                if lattice.bases[a].is_local() {
                    lattice.dims[a].min(4)
                } else {
                    lattice.dims[a]
                }
            })
            .product();
        if !use_attributes && n > 64 && support <= 64 {
            return self.sparse_full_buffers(&points);
        }
        let mut weights = vec![0.0f64; n];
        let stride = if use_attributes { 64 } else { n };
        let mut all = vec![0.0f32; points.len() * stride];
        for (p, row) in points.iter().zip(all.chunks_exact_mut(stride)) {
            self.source.lattice.weights(*p, &mut weights);
            for (slot, w) in row.iter_mut().zip(&weights) {
                *slot = *w as f32;
            }
        }
        let full = |blend, attribute_buffers, words| BlendBuffers {
            blend,
            top: None,
            attribute_buffers,
            words,
            compute_kind: ComputeKind::Full,
            top_k: 4,
            implicit_last: true,
            full_sparse: false,
        };
        if !use_attributes {
            self.check_storage(all.len() as u64 * 4, "all weights")?;
            let words = Buffer::with_data(ctx, "all weights", storage, &all)?;
            return Ok(full(VertexBlend::FullStorage, Vec::new(), words));
        }
        // The pre-pass reads n weights per vertex; the attributes carry 64. When the compact
        // copy exceeds the storage range only the vertex-shader path exists (the pre-pass
        // refuses; see `BlendData::prepass_ready`).
        let compact_bytes = (points.len() * n * 4) as u64;
        let words = if compact_bytes <= limits.max_storage_buffer_range as u64 {
            let compact: Vec<f32> = all
                .chunks_exact(64)
                .flat_map(|row| row[..n].iter().copied())
                .collect();
            Buffer::with_data(ctx, "all weights", storage, &compact)?
        } else {
            self.no_words()?
        };
        let attributes = Buffer::with_data(
            ctx,
            "all weights (attributes)",
            vk::BufferUsageFlags::VERTEX_BUFFER,
            &all,
        )?;
        Ok(full(VertexBlend::FullAttributes, vec![attributes], words))
    }

    /// full64 as 64 (CV index, weight) pairs per vertex, the index's bits in an f32 slot; the
    /// unused pairs are (0, 0). Read by the storage path and the pre-pass (`FULL_SPARSE`).
    fn sparse_full_buffers(&self, points: &[glam::DVec3]) -> Result<BlendBuffers> {
        let lattice = &self.source.lattice;
        let mut weights = vec![0.0f64; lattice.cv_count()];
        let mut pairs = vec![0.0f32; points.len() * 128];
        for (p, row) in points.iter().zip(pairs.chunks_exact_mut(128)) {
            lattice.weights(*p, &mut weights);
            let mut slot = 0;
            for (index, &w) in weights.iter().enumerate() {
                if w != 0.0 && slot < 64 {
                    row[2 * slot] = f32::from_bits(index as u32);
                    row[2 * slot + 1] = w as f32;
                    slot += 1;
                }
            }
        }
        self.check_storage(pairs.len() as u64 * 4, "the 64 weights with their indices")?;
        let words = Buffer::with_data(
            &self.ctx,
            "64 weights with their indices",
            vk::BufferUsageFlags::STORAGE_BUFFER,
            &pairs,
        )?;
        Ok(BlendBuffers {
            blend: VertexBlend::FullStorage,
            top: None,
            attribute_buffers: Vec::new(),
            words,
            compute_kind: ComputeKind::Full,
            top_k: 4,
            implicit_last: true,
            full_sparse: true,
        })
    }
}
