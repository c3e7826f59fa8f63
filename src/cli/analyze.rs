//! `crusher analyze`: the pruning report for a model in a lattice.

use std::path::PathBuf;

use clap::Args;

use crate::ffd::Palette;
use crate::ffd::file::LatticeFile;
use crate::report::pruning;
use crate::{Result, assets, output};

/// `crusher analyze`.
#[derive(Debug, Clone, Args)]
pub struct AnalyzeArgs {
    /// OBJ model, or a built-in (`builtin:taxi`, `builtin:lander-car`, `builtin:arm`).
    #[arg(long)]
    pub model: PathBuf,
    /// Lattice JSON file or `lander` (default: 4x4x4 fitted around the model). If it moves CVs,
    /// that deformation is reported too.
    #[arg(long)]
    pub lattice: Option<PathBuf>,
    /// Directory for analysis.json and pruning.png.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `crusher analyze`.
pub fn run(args: &AnalyzeArgs, quiet: bool) -> Result<()> {
    output::create_dir(&args.out)?;
    let loaded = assets::load_model(&args.model)?;
    let points = loaded.lattice_points();
    let (lattice, palette) = LatticeFile::load_or_fitted(args.lattice.as_deref(), &points)?;
    let extra = (palette != Palette::identity(&lattice)).then_some(("lattice-file", &palette));
    let model = args.model.display().to_string();
    let progress = super::spinner(quiet, format!("analysing {} positions", points.len()));
    let report = pruning::analyze(&model, &lattice, &points, extra)?;
    progress.finish_and_clear();
    print!("{}", report.table());
    let json_path = args.out.join("analysis.json");
    output::write_bytes(&json_path, report.to_json().as_bytes())?;
    let chart_path = args.out.join("pruning.png");
    report.chart(&chart_path)?;
    log::info!("wrote {} and {}", json_path.display(), chart_path.display());
    Ok(())
}
