//! Pipeline variants: which compiled shader, which specialisation constants and which vertex
//! inputs each (blend mode, normals, palette, pass) combination needs, and a cache that builds
//! each pipeline once on first use. What the shaders expect (blend kinds, constants, locations)
//! is `render::shader_interface`'s.

use std::collections::HashMap;
use std::sync::Arc;

use ash::vk;

use super::gpu_mesh::ColorVertex;
use super::shader_interface::{
    ComputeKind, DeformSpec, PREPASS_VERTICES_PER_INVOCATION, PaletteBinding, SkinStep,
    SpecConstant, SurfaceOutput, TopFormats, VertexBlend, skin_location, uv_location,
};
use super::shaders;
use crate::Result;
use crate::ffd::prune::{IndexFormat, WeightFormat};
use crate::gpu::{Context, GraphicsPipelineDesc, Pipeline, PipelineLayout, ShaderModule};
use crate::mesh::SurfaceVertex;
use crate::view::ViewMode;

/// Which pass a surface pipeline draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Pass {
    Toon,
    /// The inverted hull.
    Outline,
    /// An open mesh's silhouette edges, extruded by `edges.geom` from triangles with
    /// adjacency (`Mesh::adjacency_indices`); only where the device has geometry shaders.
    Edges,
}

/// Everything that selects one surface pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SurfaceKey {
    pub blend: VertexBlend,
    pub palette: PaletteBinding,
    pub output: SurfaceOutput,
    pub pass: Pass,
    pub view: ViewMode,
    pub spec: DeformSpec,
    pub top: Option<TopFormats>,
    /// The skin step after the lattice part (full and exact blends of skinned meshes).
    pub skin: SkinStep,
}

/// Everything that selects one deformation compute pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ComputeKey {
    pub kind: ComputeKind,
    pub palette: PaletteBinding,
    /// Adds the skin step after the lattice blend (full and exact kinds of a skinned mesh).
    pub skin: SkinStep,
    pub spec: DeformSpec,
}

/// Builds and keeps pipelines by key.
pub struct PipelineCache {
    surface: HashMap<SurfaceKey, Pipeline>,
    compute: HashMap<ComputeKey, Pipeline>,
    normals: Option<Pipeline>,
    overlay: HashMap<i32, Pipeline>,
    color_format: vk::Format,
    depth_format: vk::Format,
    samples: vk::SampleCountFlags,
    ctx: Arc<Context>,
}

impl PipelineCache {
    pub fn new(
        ctx: &Arc<Context>,
        color_format: vk::Format,
        depth_format: vk::Format,
        samples: vk::SampleCountFlags,
    ) -> Self {
        Self {
            surface: HashMap::new(),
            compute: HashMap::new(),
            normals: None,
            overlay: HashMap::new(),
            color_format,
            depth_format,
            samples,
            ctx: ctx.clone(),
        }
    }

    /// The surface pipeline for `key`, built on first use with `layout`.
    pub fn surface(&mut self, key: SurfaceKey, layout: &PipelineLayout) -> Result<vk::Pipeline> {
        if let Some(p) = self.surface.get(&key) {
            return Ok(p.raw);
        }
        let ctx = self.ctx.clone();
        let vertex = ShaderModule::new(
            &ctx,
            "surface.vert",
            surface_spirv(key.blend, key.palette, key.output, key.skin),
        )?;
        let fragment_spirv = match key.pass {
            Pass::Toon => shaders::TOON_FRAG,
            Pass::Outline | Pass::Edges => shaders::OUTLINE_FRAG,
        };
        let fragment = ShaderModule::new(&ctx, "fragment", fragment_spirv)?;
        let geometry = match key.pass {
            Pass::Edges => Some(ShaderModule::new(&ctx, "edges.geom", shaders::EDGES_GEOM)?),
            Pass::Toon | Pass::Outline => None,
        };
        let (bindings, attributes) = vertex_inputs(key.blend, key.top, key.skin);
        let pass = match key.pass {
            Pass::Toon => 0,
            Pass::Outline => 1,
            Pass::Edges => 2,
        };
        let (entries, data) = key.spec.values(&[
            (SpecConstant::Pass, pass),
            (SpecConstant::ViewMode, key.view as i32),
        ]);
        let specialization = vk::SpecializationInfo::default()
            .map_entries(&entries)
            .data(&data);
        let desc = GraphicsPipelineDesc {
            vertex_bindings: &bindings,
            vertex_attributes: &attributes,
            topology: match key.pass {
                Pass::Edges => vk::PrimitiveTopology::TRIANGLE_LIST_WITH_ADJACENCY,
                Pass::Toon | Pass::Outline => vk::PrimitiveTopology::TRIANGLE_LIST,
            },
            polygon_mode: vk::PolygonMode::FILL,
            // Set per mesh at draw time (`set_sidedness`): closed meshes cull back faces, and the
            // outline is the inverted hull, where only back faces, pushed out, show.
            cull_mode: vk::CullModeFlags::BACK,
            dynamic_sidedness: true,
            front_face: vk::FrontFace::COUNTER_CLOCKWISE,
            depth_test: true,
            depth_write: true,
            depth_compare: vk::CompareOp::LESS_OR_EQUAL,
            depth_bias: None,
            alpha_blend: false,
            color_format: self.color_format,
            depth_format: self.depth_format,
            samples: self.samples,
            vertex_specialization: Some(&specialization),
            rasterizer_discard: false,
            geometry: geometry.as_ref(),
        };
        let pipeline = Pipeline::graphics(&ctx, "surface", &vertex, &fragment, layout, &desc)?;
        let raw = pipeline.raw;
        self.surface.insert(key, pipeline);
        Ok(raw)
    }

    /// The deformation compute pipeline for `key`.
    pub fn compute(&mut self, key: ComputeKey, layout: &PipelineLayout) -> Result<vk::Pipeline> {
        if let Some(p) = self.compute.get(&key) {
            return Ok(p.raw);
        }
        let spirv = match (key.palette, key.skin) {
            (PaletteBinding::Uniform, SkinStep::Rigid) => shaders::DEFORM_COMP__PALETTE_UBO__RIGID,
            (PaletteBinding::Uniform, SkinStep::Skinned) => {
                shaders::DEFORM_COMP__PALETTE_UBO__SKINNED
            }
            (PaletteBinding::Storage, SkinStep::Rigid) => shaders::DEFORM_COMP__PALETTE_SSBO__RIGID,
            (PaletteBinding::Storage, SkinStep::Skinned) => {
                shaders::DEFORM_COMP__PALETTE_SSBO__SKINNED
            }
        };
        let module = ShaderModule::new(&self.ctx, "deform.comp", spirv)?;
        let (entries, data) = key.spec.values(&[
            (SpecConstant::BlendKind, key.kind as i32),
            (
                SpecConstant::VerticesPerInvocation,
                PREPASS_VERTICES_PER_INVOCATION as i32,
            ),
        ]);
        let specialization = vk::SpecializationInfo::default()
            .map_entries(&entries)
            .data(&data);
        let pipeline = Pipeline::compute(
            &self.ctx,
            "deform.comp",
            &module,
            layout,
            Some(&specialization),
        )?;
        let raw = pipeline.raw;
        self.compute.insert(key, pipeline);
        Ok(raw)
    }

    /// The normal-recomputation compute pipeline.
    pub fn normals(&mut self, layout: &PipelineLayout) -> Result<vk::Pipeline> {
        if let Some(p) = &self.normals {
            return Ok(p.raw);
        }
        let module = ShaderModule::new(&self.ctx, "normals.comp", shaders::NORMALS_COMP)?;
        let pipeline = Pipeline::compute(&self.ctx, "normals.comp", &module, layout, None)?;
        let raw = pipeline.raw;
        self.normals = Some(pipeline);
        Ok(raw)
    }
}

impl PipelineCache {
    /// The overlay pipeline for `topology` (triangle, line or point list).
    pub fn overlay(
        &mut self,
        topology: vk::PrimitiveTopology,
        layout: &PipelineLayout,
    ) -> Result<vk::Pipeline> {
        if let Some(p) = self.overlay.get(&topology.as_raw()) {
            return Ok(p.raw);
        }
        let vertex = ShaderModule::new(&self.ctx, "overlay.vert", shaders::OVERLAY_VERT)?;
        let fragment = ShaderModule::new(&self.ctx, "overlay.frag", shaders::OVERLAY_FRAG)?;
        let bindings = [vk::VertexInputBindingDescription {
            binding: 0,
            stride: std::mem::size_of::<crate::overlay::ColoredVertex>() as u32,
            input_rate: vk::VertexInputRate::VERTEX,
        }];
        let attributes = [
            vk::VertexInputAttributeDescription {
                location: 0,
                binding: 0,
                format: vk::Format::R32G32B32_SFLOAT,
                offset: 0,
            },
            vk::VertexInputAttributeDescription {
                location: 1,
                binding: 0,
                format: vk::Format::R8G8B8A8_UNORM,
                offset: 12,
            },
        ];
        let desc = GraphicsPipelineDesc {
            vertex_bindings: &bindings,
            vertex_attributes: &attributes,
            topology,
            polygon_mode: vk::PolygonMode::FILL,
            cull_mode: vk::CullModeFlags::NONE,
            dynamic_sidedness: false,
            front_face: vk::FrontFace::COUNTER_CLOCKWISE,
            depth_test: true,
            depth_write: true,
            depth_compare: vk::CompareOp::LESS_OR_EQUAL,
            depth_bias: None,
            alpha_blend: false,
            color_format: self.color_format,
            depth_format: self.depth_format,
            samples: self.samples,
            vertex_specialization: None,
            rasterizer_discard: false,
            geometry: None,
        };
        let pipeline = Pipeline::graphics(&self.ctx, "overlay", &vertex, &fragment, layout, &desc)?;
        let raw = pipeline.raw;
        self.overlay.insert(topology.as_raw(), pipeline);
        Ok(raw)
    }
}

fn surface_spirv(
    blend: VertexBlend,
    palette: PaletteBinding,
    output: SurfaceOutput,
    skin: SkinStep,
) -> &'static [u8] {
    use shaders::*;
    macro_rules! pick {
        ($none:ident, $top4:ident, $top8:ident, $fa:ident, $fs:ident, $exact:ident, $fa_skin:ident, $fs_skin:ident, $exact_skin:ident, $placed:ident, $instances:ident) => {
            match (blend, skin) {
                (VertexBlend::None, _) => $none,
                (VertexBlend::Placed, _) => $placed,
                (VertexBlend::Instances, _) => $instances,
                (VertexBlend::Top4, _) => $top4,
                (VertexBlend::Top8, _) => $top8,
                (VertexBlend::FullAttributes, SkinStep::Rigid) => $fa,
                (VertexBlend::FullStorage, SkinStep::Rigid) => $fs,
                (VertexBlend::Exact, SkinStep::Rigid) => $exact,
                (VertexBlend::FullAttributes, SkinStep::Skinned) => $fa_skin,
                (VertexBlend::FullStorage, SkinStep::Skinned) => $fs_skin,
                (VertexBlend::Exact, SkinStep::Skinned) => $exact_skin,
            }
        };
    }
    match (palette, output) {
        (PaletteBinding::Uniform, SurfaceOutput::Draw) => pick!(
            SURFACE_VERT__BLEND_NONE__PALETTE_UBO__DRAW,
            SURFACE_VERT__BLEND_TOP4__PALETTE_UBO__DRAW,
            SURFACE_VERT__BLEND_TOP8__PALETTE_UBO__DRAW,
            SURFACE_VERT__BLEND_FULL_ATTR__PALETTE_UBO__DRAW,
            SURFACE_VERT__BLEND_FULL_SSBO__PALETTE_UBO__DRAW,
            SURFACE_VERT__BLEND_EXACT__PALETTE_UBO__DRAW,
            SURFACE_VERT__BLEND_FULL_ATTR_SKIN__PALETTE_UBO__DRAW,
            SURFACE_VERT__BLEND_FULL_SSBO_SKIN__PALETTE_UBO__DRAW,
            SURFACE_VERT__BLEND_EXACT_SKIN__PALETTE_UBO__DRAW,
            SURFACE_VERT__BLEND_PLACED__PALETTE_UBO__DRAW,
            SURFACE_VERT__BLEND_INSTANCES__PALETTE_UBO__DRAW
        ),
        (PaletteBinding::Uniform, SurfaceOutput::Capture) => pick!(
            SURFACE_VERT__BLEND_NONE__PALETTE_UBO__CAPTURE,
            SURFACE_VERT__BLEND_TOP4__PALETTE_UBO__CAPTURE,
            SURFACE_VERT__BLEND_TOP8__PALETTE_UBO__CAPTURE,
            SURFACE_VERT__BLEND_FULL_ATTR__PALETTE_UBO__CAPTURE,
            SURFACE_VERT__BLEND_FULL_SSBO__PALETTE_UBO__CAPTURE,
            SURFACE_VERT__BLEND_EXACT__PALETTE_UBO__CAPTURE,
            SURFACE_VERT__BLEND_FULL_ATTR_SKIN__PALETTE_UBO__CAPTURE,
            SURFACE_VERT__BLEND_FULL_SSBO_SKIN__PALETTE_UBO__CAPTURE,
            SURFACE_VERT__BLEND_EXACT_SKIN__PALETTE_UBO__CAPTURE,
            SURFACE_VERT__BLEND_PLACED__PALETTE_UBO__CAPTURE,
            SURFACE_VERT__BLEND_INSTANCES__PALETTE_UBO__CAPTURE
        ),
        (PaletteBinding::Storage, SurfaceOutput::Draw) => pick!(
            SURFACE_VERT__BLEND_NONE__PALETTE_SSBO__DRAW,
            SURFACE_VERT__BLEND_TOP4__PALETTE_SSBO__DRAW,
            SURFACE_VERT__BLEND_TOP8__PALETTE_SSBO__DRAW,
            SURFACE_VERT__BLEND_FULL_ATTR__PALETTE_SSBO__DRAW,
            SURFACE_VERT__BLEND_FULL_SSBO__PALETTE_SSBO__DRAW,
            SURFACE_VERT__BLEND_EXACT__PALETTE_SSBO__DRAW,
            SURFACE_VERT__BLEND_FULL_ATTR_SKIN__PALETTE_SSBO__DRAW,
            SURFACE_VERT__BLEND_FULL_SSBO_SKIN__PALETTE_SSBO__DRAW,
            SURFACE_VERT__BLEND_EXACT_SKIN__PALETTE_SSBO__DRAW,
            SURFACE_VERT__BLEND_PLACED__PALETTE_SSBO__DRAW,
            SURFACE_VERT__BLEND_INSTANCES__PALETTE_SSBO__DRAW
        ),
        (PaletteBinding::Storage, SurfaceOutput::Capture) => pick!(
            SURFACE_VERT__BLEND_NONE__PALETTE_SSBO__CAPTURE,
            SURFACE_VERT__BLEND_TOP4__PALETTE_SSBO__CAPTURE,
            SURFACE_VERT__BLEND_TOP8__PALETTE_SSBO__CAPTURE,
            SURFACE_VERT__BLEND_FULL_ATTR__PALETTE_SSBO__CAPTURE,
            SURFACE_VERT__BLEND_FULL_SSBO__PALETTE_SSBO__CAPTURE,
            SURFACE_VERT__BLEND_EXACT__PALETTE_SSBO__CAPTURE,
            SURFACE_VERT__BLEND_FULL_ATTR_SKIN__PALETTE_SSBO__CAPTURE,
            SURFACE_VERT__BLEND_FULL_SSBO_SKIN__PALETTE_SSBO__CAPTURE,
            SURFACE_VERT__BLEND_EXACT_SKIN__PALETTE_SSBO__CAPTURE,
            SURFACE_VERT__BLEND_PLACED__PALETTE_SSBO__CAPTURE,
            SURFACE_VERT__BLEND_INSTANCES__PALETTE_SSBO__CAPTURE
        ),
    }
}

fn vertex_inputs(
    blend: VertexBlend,
    top: Option<TopFormats>,
    skin: SkinStep,
) -> (
    Vec<vk::VertexInputBindingDescription>,
    Vec<vk::VertexInputAttributeDescription>,
) {
    let binding = |binding: u32, stride: u32| vk::VertexInputBindingDescription {
        binding,
        stride,
        input_rate: vk::VertexInputRate::VERTEX,
    };
    let attribute = |location: u32, binding: u32, format: vk::Format, offset: u32| {
        vk::VertexInputAttributeDescription {
            location,
            binding,
            format,
            offset,
        }
    };
    let mut bindings = vec![
        binding(0, std::mem::size_of::<SurfaceVertex>() as u32),
        binding(1, std::mem::size_of::<ColorVertex>() as u32),
    ];
    let mut attributes = vec![
        attribute(2, 1, vk::Format::R8G8B8A8_UNORM, 0),
        attribute(uv_location(blend, skin), 1, vk::Format::R32G32_SFLOAT, 4),
    ];
    if blend != VertexBlend::Instances {
        // Instances read their deformed surface from storage instead.
        attributes.splice(
            0..0,
            [
                attribute(0, 0, vk::Format::R32G32B32_SFLOAT, 0),
                attribute(1, 0, vk::Format::R32G32B32_SFLOAT, 12),
            ],
        );
    }
    match blend {
        VertexBlend::Top4 | VertexBlend::Top8 => {
            let sets = if blend == VertexBlend::Top8 { 2 } else { 1 };
            let formats = top.unwrap_or(TopFormats {
                indices: IndexFormat::U8,
                weights: WeightFormat::Unorm16,
            });
            let (index_format, index_size) = match formats.indices {
                IndexFormat::U8 => (vk::Format::R8G8B8A8_UINT, 4),
                IndexFormat::U16 => (vk::Format::R16G16B16A16_UINT, 8),
            };
            let (weight_format, weight_size) = match formats.weights {
                WeightFormat::Unorm16 => (vk::Format::R16G16B16A16_UNORM, 8),
                WeightFormat::F32 => (vk::Format::R32G32B32A32_SFLOAT, 16),
            };
            bindings.push(binding(2, index_size * sets));
            bindings.push(binding(3, weight_size * sets));
            for set in 0..sets {
                attributes.push(attribute(3 + 2 * set, 2, index_format, index_size * set));
                attributes.push(attribute(4 + 2 * set, 3, weight_format, weight_size * set));
            }
        }
        VertexBlend::FullAttributes => {
            bindings.push(binding(2, 64 * 4));
            for i in 0..16 {
                attributes.push(attribute(3 + i, 2, vk::Format::R32G32B32A32_SFLOAT, i * 16));
            }
        }
        VertexBlend::None
        | VertexBlend::FullStorage
        | VertexBlend::Exact
        | VertexBlend::Placed
        | VertexBlend::Instances => {}
    }
    if skin == SkinStep::Skinned {
        // The next two bindings (after the blend's own): the other bones' palette indices
        // (8 × u8) and weights (8 × f32), bound in that order after the blend's attribute
        // buffers; each is read as two four-wide attributes.
        let location = skin_location(blend);
        let first = bindings.len() as u32;
        bindings.push(binding(first, 8));
        bindings.push(binding(first + 1, 32));
        for set in 0..2 {
            attributes.push(attribute(
                location + 2 * set,
                first,
                vk::Format::R8G8B8A8_UINT,
                4 * set,
            ));
            attributes.push(attribute(
                location + 2 * set + 1,
                first + 1,
                vk::Format::R32G32B32A32_SFLOAT,
                16 * set,
            ));
        }
    }
    (bindings, attributes)
}
