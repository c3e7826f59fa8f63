//! Writing output files so that nothing half-written is ever left looking complete.
//!
//! Every file crusher writes goes to a temporary sibling (`.NAME.tmp-PID`) first and is renamed
//! over the destination only once it is fully written and flushed. A failure removes the
//! temporary file and leaves any earlier destination untouched.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::{Error, Result};

/// A file written in place of `path`: bytes go to the temporary sibling, [`AtomicFile::commit`]
/// flushes, syncs and renames it over `path`, and dropping it uncommitted removes it. For outputs
/// written piece by piece (the GIF, one frame at a time).
pub struct AtomicFile {
    path: PathBuf,
    temporary: PathBuf,
    writer: Option<BufWriter<fs::File>>,
}

impl AtomicFile {
    /// Starts writing `path`.
    pub fn create(path: &Path) -> Result<Self> {
        let temporary = temporary_sibling(path)?;
        let file = fs::File::create(&temporary).map_err(|e| write_error(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            temporary,
            writer: Some(BufWriter::new(file)),
        })
    }

    /// Finishes the file and puts it in place.
    pub fn commit(mut self) -> Result<()> {
        let result = (|| -> std::io::Result<()> {
            let writer = self
                .writer
                .take()
                .ok_or_else(|| std::io::Error::other("closed"))?;
            let file = writer.into_inner().map_err(|e| e.into_error())?;
            file.sync_all()?;
            fs::rename(&self.temporary, &self.path)
        })();
        result.map_err(|e| write_error(&self.path, e))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        match self.writer.as_mut() {
            Some(writer) => writer.write(bytes),
            None => Err(std::io::Error::other("the file is closed")),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match self.writer.as_mut() {
            Some(writer) => writer.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // Uncommitted (an error, or a commit that failed): nothing may look complete. After a
        // commit the temporary name is gone and this does nothing.
        drop(self.writer.take());
        let _ = fs::remove_file(&self.temporary);
    }
}

fn write_error(path: &Path, source: std::io::Error) -> Error {
    let reason = std::io::Error::new(source.kind(), format!("cannot write it: {source}"));
    Error::io(path, reason)
}

/// Writes `path` atomically: `fill` writes the whole contents into a buffered temporary file.
pub fn write_atomically(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let mut file = AtomicFile::create(path)?;
    fill(&mut file).map_err(|e| write_error(path, e))?;
    file.commit()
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

/// Removes the plain files directly in `dir` whose names a command owns (`is_own`), and
/// returns how many: an earlier run's outputs, so that a folder never mixes two runs. Other
/// files, and folders, stay.
pub fn remove_earlier_outputs(dir: &Path, is_own: impl Fn(&str) -> bool) -> Result<usize> {
    let mut removed = 0;
    for entry in fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if is_file && entry.file_name().to_str().is_some_and(&is_own) {
            fs::remove_file(entry.path()).map_err(|e| Error::io(entry.path(), e))?;
            removed += 1;
        }
    }
    Ok(removed)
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
    fn a_streamed_file_appears_only_when_committed() {
        let dir = std::env::temp_dir().join(format!("crusher-atomic-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let target = dir.join("stream.gif");
        {
            let mut file = AtomicFile::create(&target).unwrap();
            file.write_all(b"first half").unwrap();
            // Dropped without a commit: an error part-way through.
        }
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 0, "something was left");
        let mut file = AtomicFile::create(&target).unwrap();
        file.write_all(b"whole").unwrap();
        assert!(!target.exists(), "visible before the commit");
        file.commit().unwrap();
        assert_eq!(fs::read(&target).unwrap(), b"whole");
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 1);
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
