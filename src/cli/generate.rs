//! `crusher generate`: dense test meshes as OBJ files, for profiling sweeps and for timing
//! other tools (Blender's Lattice modifier) on exactly the same mesh.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use crate::mesh::{generate, obj_text};
use crate::{Error, Result, assets, output};

/// What to generate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Shape {
    /// A closed UV ellipsoid with at least N vertices, filling the model's bounds.
    Ellipsoid,
    /// The model itself, subdivided by the fewest levels that give at least N vertices.
    Subdivide,
}

/// `crusher generate`.
#[derive(Debug, Clone, Args)]
pub struct GenerateArgs {
    /// Vertex count to reach.
    #[arg(long)]
    pub vertices: usize,
    /// The model whose bounds (ellipsoid) or surface (subdivide) to use.
    #[arg(long, default_value = assets::TAXI_NAME)]
    pub like: PathBuf,
    /// Which mesh to make.
    #[arg(long, value_enum, default_value_t = Shape::Ellipsoid)]
    pub shape: Shape,
    /// OBJ file to write (its MTL is written beside it).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `crusher generate`.
pub fn run(args: &GenerateArgs, quiet: bool) -> Result<()> {
    if !args
        .out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("obj"))
    {
        return Err(Error::Invalid(format!(
            "output `{}` must end in .obj",
            args.out.display()
        )));
    }
    if args.vertices == 0 || args.vertices > 20_000_000 {
        return Err(Error::Invalid(format!(
            "--vertices {}: use 1 to 20 million",
            args.vertices
        )));
    }
    output::ensure_parent(&args.out)?;
    let progress = super::spinner(
        quiet,
        format!(
            "making {} vertices -> {}",
            args.vertices,
            args.out.display()
        ),
    );
    let model = assets::load_model(&args.like)?.mesh;
    let mesh = match args.shape {
        Shape::Ellipsoid => generate::ellipsoid(&model.bounds(), args.vertices, [1.0, 0.8, 0.0]),
        Shape::Subdivide => generate::subdivide_to(&model, args.vertices),
    };
    let mtl_path = args.out.with_extension("mtl");
    let mtl_name = mtl_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (obj, mtl) = obj_text::write_obj(&mesh, &mtl_name);
    output::write_bytes(&mtl_path, mtl.as_bytes())?;
    output::write_bytes(&args.out, obj.as_bytes())?;
    progress.finish_and_clear();
    log::info!(
        "wrote {} ({} vertices, {} triangles)",
        args.out.display(),
        mesh.vertex_count(),
        mesh.triangle_count()
    );
    Ok(())
}
