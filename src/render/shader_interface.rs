//! The interface between the Rust side and the shaders, named once: how the vertex shader
//! gets its deformed vertex ([`VertexBlend`]), which deformation the compute pre-pass runs
//! ([`ComputeKind`]), the packed top-K formats, the deformation's specialisation constants
//! ([`DeformSpec`]) and their ids ([`SpecConstant`], checked against the GLSL by this module's
//! tests), the vertex-attribute locations and the pre-pass's vertices per invocation.
//!
//! Vertex bindings: 0 surface (position + normal), 1 colour, 2 blend indices or all 64
//! weights, 3 blend weights.

use ash::vk;

use crate::ffd::basis::Basis;
use crate::ffd::prune::{IndexFormat, WeightFormat};
use crate::ffd::{Lattice, NormalMode, OutsidePolicy};

/// How many vertices one pre-pass invocation deforms (`VERTICES_PER_INVOCATION` in
/// `shaders/deform.comp`): it loads the palette once for all of them, 64 vertices apart.
pub const PREPASS_VERTICES_PER_INVOCATION: u32 = 4;

/// Every specialisation constant of the shaders, by its `constant_id` (`shaders/deform.glsl`,
/// `deform.comp`, `surface.vert`, `common.glsl`); [`SpecConstant::glsl_name`] is its name
/// there, which this module's tests check against the GLSL.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SpecConstant {
    Normals = 0,
    MatrixPalette = 1,
    CvCount = 2,
    Nx = 3,
    Ny = 4,
    Nz = 5,
    Outside = 6,
    ImplicitLast = 7,
    TopK = 8,
    BlendKind = 9,
    Pass = 10,
    Terms = 11,
    ViewMode = 12,
    BoneCount = 13,
    BasisU = 14,
    BasisV = 15,
    BasisW = 16,
    Strength = 17,
    FullSparse = 18,
    VerticesPerInvocation = 19,
    Instanced = 20,
}

impl SpecConstant {
    /// Every constant, in id order.
    #[cfg(test)]
    pub const ALL: [SpecConstant; 21] = [
        Self::Normals,
        Self::MatrixPalette,
        Self::CvCount,
        Self::Nx,
        Self::Ny,
        Self::Nz,
        Self::Outside,
        Self::ImplicitLast,
        Self::TopK,
        Self::BlendKind,
        Self::Pass,
        Self::Terms,
        Self::ViewMode,
        Self::BoneCount,
        Self::BasisU,
        Self::BasisV,
        Self::BasisW,
        Self::Strength,
        Self::FullSparse,
        Self::VerticesPerInvocation,
        Self::Instanced,
    ];

    /// Its `constant_id`.
    #[must_use]
    pub fn id(self) -> u32 {
        self as u32
    }

    /// Its name in the GLSL.
    #[cfg(test)]
    #[must_use]
    pub fn glsl_name(self) -> &'static str {
        match self {
            Self::Normals => "NORMALS",
            Self::MatrixPalette => "MATRIX_PALETTE",
            Self::CvCount => "CV_COUNT",
            Self::Nx => "NX",
            Self::Ny => "NY",
            Self::Nz => "NZ",
            Self::Outside => "OUTSIDE",
            Self::ImplicitLast => "IMPLICIT_LAST",
            Self::TopK => "TOP_K",
            Self::BlendKind => "BLEND_KIND",
            Self::Pass => "PASS",
            Self::Terms => "TERMS",
            Self::ViewMode => "VIEW_MODE",
            Self::BoneCount => "BONE_COUNT",
            Self::BasisU => "BASIS_U",
            Self::BasisV => "BASIS_V",
            Self::BasisW => "BASIS_W",
            Self::Strength => "STRENGTH",
            Self::FullSparse => "FULL_SPARSE",
            Self::VerticesPerInvocation => "VERTICES_PER_INVOCATION",
            Self::Instanced => "INSTANCED",
        }
    }
}

/// Where the palette is bound: a uniform buffer while it fits `maxUniformBufferRange`, else a
/// storage buffer (the `PALETTE_UBO` and `PALETTE_SSBO` variants of the shaders).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PaletteBinding {
    Uniform,
    Storage,
}

impl PaletteBinding {
    /// The descriptor type of the palette bindings.
    #[must_use]
    pub fn descriptor_type(self) -> vk::DescriptorType {
        match self {
            PaletteBinding::Uniform => vk::DescriptorType::UNIFORM_BUFFER,
            PaletteBinding::Storage => vk::DescriptorType::STORAGE_BUFFER,
        }
    }
}

/// What a surface vertex shader writes besides the vertex it draws: nothing, or the deformed
/// surface into the capture buffer (the `DRAW` and `CAPTURE` variants).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SurfaceOutput {
    Draw,
    Capture,
}

/// Whether a blend ends with the skin step (the other bones of a skinned mesh, after the
/// lattice part: its full and exact blends), the `SKINNED` shader variants, or not (`RIGID`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SkinStep {
    Rigid,
    Skinned,
}

/// How the vertex shader gets its deformed vertex.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VertexBlend {
    /// The vertex buffer already holds the surface to draw (rest, CPU-deformed or pre-passed).
    None,
    Top4,
    Top8,
    /// All weights as 16 vec4 vertex attributes.
    FullAttributes,
    /// All weights read from a storage buffer.
    FullStorage,
    /// (u, v, w) from the rest position; Bernstein basis in the shader.
    Exact,
    /// An instance of a shared mesh undeformed: the rest surface placed as the instance is.
    Placed,
    /// An instance of a shared mesh from its part of the deformed buffer (CPU-deformed or
    /// pre-passed).
    Instances,
}

/// Which deformation the compute pre-pass runs: `BLEND_KIND` in `shaders/deform.comp`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ComputeKind {
    /// The rest surface as it is.
    Copy = 0,
    /// The packed top-K weights from storage.
    TopK = 1,
    /// All weights from storage.
    Full = 2,
    /// The Bernstein basis evaluated per vertex.
    Exact = 3,
}

/// The specialisation constants of the deformation code, typed; they become the shader's
/// integers only where the specialisation data is written (`DeformSpec::values`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct DeformSpec {
    /// Rest, blended or Jacobian (recomputed normals are made afterwards from rest ones).
    pub normals: NormalMode,
    pub matrix_palette: bool,
    pub cv_count: usize,
    pub dims: [usize; 3],
    pub outside: OutsidePolicy,
    pub implicit_last: bool,
    pub top_k: usize,
    /// Skinning matrices after the CV block of the palette (0: not skinned).
    pub bone_count: usize,
    /// The basis of each axis (`BASIS_*` in `shaders/deform.glsl`).
    pub bases: [Basis; 3],
    /// The lattice's strength, as f32 bits (a specialisation constant is 32 bits).
    pub strength_bits: u32,
    /// full64's weights are stored as 64 (index, weight) pairs per vertex.
    pub full_sparse: bool,
    /// The mesh is drawn as instances, each placed and deformed by its own records (set 1,
    /// binding 8) and palette.
    pub instanced: bool,
}

impl DeformSpec {
    /// Constants for `lattice` with the given normal mode and palette kind.
    #[must_use]
    pub fn new(lattice: &Lattice, normals: NormalMode, matrix_palette: bool) -> Self {
        Self {
            normals: match normals {
                NormalMode::Recompute => NormalMode::Rest,
                other => other,
            },
            matrix_palette,
            cv_count: lattice.cv_count(),
            dims: lattice.dims,
            outside: lattice.outside,
            implicit_last: true,
            top_k: 4,
            bone_count: 0,
            bases: lattice.bases,
            strength_bits: (lattice.strength as f32).to_bits(),
            full_sparse: false,
            instanced: false,
        }
    }

    /// Constants for drawing a surface that needs no deformation.
    #[must_use]
    pub fn passthrough() -> Self {
        Self {
            normals: NormalMode::Rest,
            matrix_palette: false,
            cv_count: 1,
            dims: [2, 2, 2],
            outside: OutsidePolicy::Clamp,
            implicit_last: true,
            top_k: 4,
            bone_count: 0,
            bases: [Basis::Bezier; 3],
            strength_bits: 1.0f32.to_bits(),
            full_sparse: false,
            instanced: false,
        }
    }

    /// The constants as (id, value) pairs and the bytes Vulkan reads them from; `extra` adds
    /// a pipeline's own (pass, view, compute kind).
    pub(super) fn values(
        &self,
        extra: &[(SpecConstant, i32)],
    ) -> (Vec<vk::SpecializationMapEntry>, Vec<u8>) {
        let int = |v: usize| i32::try_from(v).unwrap_or(i32::MAX);
        let normals = match self.normals {
            NormalMode::Rest | NormalMode::Recompute => 0,
            NormalMode::Blended => 1,
            NormalMode::Jacobian => 2,
        };
        let outside = match self.outside {
            // `fixed` lattices never reach the shader's own evaluation (`exact` refuses them);
            // the stored-weight modes carry the rule in their weights.
            OutsidePolicy::Clamp => 0,
            OutsidePolicy::Extrapolate => 1,
            OutsidePolicy::Lander => 2,
            OutsidePolicy::Fixed => 3,
        };
        let basis = |b: Basis| match b {
            Basis::Bezier => 0,
            Basis::Bspline => 1,
            Basis::CatmullRom => 2,
            Basis::Cardinal => 3,
            Basis::Linear => 4,
        };
        let mut pairs: Vec<(SpecConstant, i32)> = vec![
            (SpecConstant::Normals, normals),
            (SpecConstant::MatrixPalette, self.matrix_palette as i32),
            (SpecConstant::CvCount, int(self.cv_count)),
            (SpecConstant::Nx, int(self.dims[0])),
            (SpecConstant::Ny, int(self.dims[1])),
            (SpecConstant::Nz, int(self.dims[2])),
            (SpecConstant::Outside, outside),
            (SpecConstant::ImplicitLast, self.implicit_last as i32),
            (SpecConstant::TopK, int(self.top_k)),
            (
                SpecConstant::Terms,
                int(self.dims.iter().copied().max().unwrap_or(4)),
            ),
            (SpecConstant::BoneCount, int(self.bone_count)),
            (SpecConstant::BasisU, basis(self.bases[0])),
            (SpecConstant::BasisV, basis(self.bases[1])),
            (SpecConstant::BasisW, basis(self.bases[2])),
            // A float constant: the same 32 bits.
            (SpecConstant::Strength, self.strength_bits as i32),
            (SpecConstant::FullSparse, self.full_sparse as i32),
            (SpecConstant::Instanced, self.instanced as i32),
        ];
        pairs.extend_from_slice(extra);
        let entries = pairs
            .iter()
            .enumerate()
            .map(|(slot, (constant, _))| vk::SpecializationMapEntry {
                constant_id: constant.id(),
                offset: (slot * 4) as u32,
                size: 4,
            })
            .collect();
        // Booleans are 32-bit VkBool32 (0 or 1), the same bytes as these i32s.
        let data = pairs.iter().flat_map(|(_, v)| v.to_ne_bytes()).collect();
        (entries, data)
    }
}

/// Formats of the packed top-K attributes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TopFormats {
    pub indices: IndexFormat,
    pub weights: WeightFormat,
}

/// Vertex attributes the surface shader of `blend` reads (two more when skinned).
#[must_use]
pub fn attribute_count(blend: VertexBlend) -> u32 {
    // Position, normal, colour, the blend's own, and the texture coordinate.
    1 + match blend {
        VertexBlend::None
        | VertexBlend::FullStorage
        | VertexBlend::Exact
        | VertexBlend::Placed
        | VertexBlend::Instances => 3,
        VertexBlend::Top4 => 5,
        VertexBlend::Top8 => 7,
        VertexBlend::FullAttributes => 3 + 16,
    }
}

/// The location of the texture coordinate (`UV_LOCATION` in `shaders/surface.vert`): after
/// every other attribute.
#[must_use]
pub fn uv_location(blend: VertexBlend, skin: SkinStep) -> u32 {
    attribute_count(blend) - 1
        + match skin {
            SkinStep::Skinned => SKIN_ATTRIBUTES,
            SkinStep::Rigid => 0,
        }
}

/// The skin step's attributes: two sets of four bone indices and four weights.
pub const SKIN_ATTRIBUTES: u32 = 4;

/// The first location of the skin attributes (`SKIN_LOCATION` in `shaders/surface.vert`).
#[must_use]
pub fn skin_location(blend: VertexBlend) -> u32 {
    if blend == VertexBlend::FullAttributes {
        19
    } else {
        3
    }
}

#[cfg(test)]
mod tests {
    use super::SpecConstant;

    /// Every `layout(constant_id = N) const TYPE NAME` of the shaders.
    fn glsl_constants() -> Vec<(u32, String)> {
        let sources = [
            include_str!("../../shaders/deform.glsl"),
            include_str!("../../shaders/deform.comp"),
            include_str!("../../shaders/surface.vert"),
            include_str!("../../shaders/common.glsl"),
        ];
        let mut found = Vec::new();
        for line in sources.iter().flat_map(|s| s.lines()) {
            let Some(rest) = line.trim().strip_prefix("layout(constant_id = ") else {
                continue;
            };
            let (id, declaration) = rest.split_once(')').unwrap();
            let name = declaration.split_whitespace().nth(2).unwrap();
            found.push((id.parse().unwrap(), name.to_string()));
        }
        found.sort();
        found.dedup();
        found
    }

    #[test]
    fn the_specialisation_constants_are_the_shaders_own() {
        let rust: Vec<(u32, String)> = SpecConstant::ALL
            .iter()
            .map(|c| (c.id(), c.glsl_name().to_string()))
            .collect();
        assert_eq!(rust, glsl_constants());
        assert!(
            SpecConstant::ALL
                .iter()
                .zip(0..)
                .all(|(c, id)| c.id() == id)
        );
    }
}
