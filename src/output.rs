//! Writing output files so that nothing half-written is ever left looking complete.
//!
//! Every file crusher writes goes to a temporary sibling (`.NAME.tmp-PID`) first and is renamed
//! over the destination only once it is fully written and flushed. A failure removes the
//! temporary file and leaves any earlier destination untouched.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::{Error, Result};

/// Writes `path` atomically: `fill` writes the whole contents into a buffered temporary file.
pub fn write_atomically(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let temporary = temporary_sibling(path)?;
    let result = (|| -> std::io::Result<()> {
        let file = fs::File::create(&temporary)?;
        let mut writer = BufWriter::new(file);
        fill(&mut writer)?;
        let file = writer.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        fs::rename(&temporary, path)
    })();
    result.map_err(|source| {
        let _ = fs::remove_file(&temporary);
        let reason = std::io::Error::new(source.kind(), format!("cannot write it: {source}"));
        Error::io(path, reason)
    })
}

/// Writes `bytes` to `path` atomically.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomically(path, |w| w.write_all(bytes))
}

/// Writes `image` as an RGB PNG, atomically.
pub fn write_png_rgb(path: &Path, image: &image::RgbImage) -> Result<()> {
    write_atomically(path, |w| {
        let encoder = image::codecs::png::PngEncoder::new(w);
        image::ImageEncoder::write_image(
            encoder,
            image.as_raw(),
            image.width(),
            image.height(),
            image::ExtendedColorType::Rgb8,
        )
        .map_err(std::io::Error::other)
    })
}

/// Writes `image` as an RGB PNG (alpha dropped), atomically.
pub fn write_png(path: &Path, image: &image::RgbaImage) -> Result<()> {
    let rgb = image::DynamicImage::ImageRgba8(image.clone()).into_rgb8();
    write_png_rgb(path, &rgb)
}

/// Creates `dir` and its parents, naming it in the error.
pub fn create_dir(dir: &Path) -> Result<()> {
    fs::create_dir_all(dir).map_err(|e| {
        // create_dir_all says only "File exists" when a file is in the way; name it.
        match dir.ancestors().find(|a| a.is_file()) {
            Some(file) => Error::Invalid(format!(
                "cannot create the output directory `{}`: `{}` is a file",
                dir.display(),
                file.display()
            )),
            None => Error::io(dir, e),
        }
    })
}

/// Checks that the directory that will hold `path` exists, creating it if needed.
pub fn ensure_parent(path: &Path) -> Result<()> {
    match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => create_dir(parent),
        _ => Ok(()),
    }
}

fn temporary_sibling(path: &Path) -> Result<PathBuf> {
    let name = path.file_name().ok_or_else(|| {
        Error::Invalid(format!(
            "output path `{}` does not name a file",
            path.display()
        ))
    })?;
    let mut temporary_name = std::ffi::OsString::from(".");
    temporary_name.push(name);
    temporary_name.push(format!(".tmp-{}", std::process::id()));
    Ok(path.with_file_name(temporary_name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_no_file() {
        let dir = std::env::temp_dir().join(format!("crusher-output-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let target = dir.join("half.bin");
        let result = write_atomically(&target, |w| {
            w.write_all(b"partial")?;
            Err(std::io::Error::other("injected"))
        });
        assert!(result.is_err());
        assert!(!target.exists());
        assert_eq!(
            fs::read_dir(&dir).unwrap().count(),
            0,
            "temporary file left behind"
        );
        write_bytes(&target, b"whole").unwrap();
        assert_eq!(fs::read(&target).unwrap(), b"whole");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn unwritable_directory_is_an_error_naming_the_path() {
        let target = Path::new("/nonexistent-crusher-dir/out.png");
        let message = write_bytes(target, b"x").unwrap_err().to_string();
        assert!(
            message.contains("/nonexistent-crusher-dir/out.png"),
            "{message}"
        );
    }
}
