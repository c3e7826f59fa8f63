//! The library's one error type.
//!
//! Every fallible library function returns [`Result`]. Each variant names what failed (a file, a
//! field, a Vulkan call or a device limit) and why, so that `main` can print a single `error:` line
//! and exit with code 2. Nothing in the library panics on bad input.

use std::path::PathBuf;

use ash::vk;

/// The crate-wide result alias.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in crusher.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },

    /// A file was read but its contents are unusable (`line` is 1-based, 0 when unknown).
    #[error("{}{}: {reason}", path.display(), line_suffix(*line))]
    Parse {
        /// The file.
        path: PathBuf,
        /// The line (1-based; 0 when unknown).
        line: usize,
        /// What is wrong.
        reason: String,
    },

    /// A named field of a structured file or option is invalid.
    #[error("{source_name}: `{field}`: {reason}")]
    Field {
        /// The file or source the field belongs to.
        source_name: String,
        /// The field's path (`simulation.ks`, `event[3].mass`).
        field: String,
        /// What is wrong with it.
        reason: String,
    },

    /// A command-line option or API argument is invalid.
    #[error("{0}")]
    Invalid(String),

    /// The Vulkan loader library could not be opened.
    #[error(
        "cannot load the Vulkan loader ({reason}); install the packages `libvulkan1 mesa-vulkan-drivers`"
    )]
    NoLoader {
        /// Why the loader could not be opened.
        reason: String,
    },

    /// No physical device satisfied crusher's requirements.
    #[error("{}", no_device_message(rejected))]
    NoDevice {
        /// Each device considered and why it was not usable.
        rejected: Vec<String>,
    },

    /// The Khronos validation layer was requested but is not installed.
    #[error(
        "validation was requested but the layer VK_LAYER_KHRONOS_validation is not installed; install the package `vulkan-validationlayers`"
    )]
    NoValidationLayer,

    /// A Vulkan call returned an error code.
    #[error("{}", vulkan_message(call, *result))]
    Vulkan {
        /// The Vulkan function.
        call: &'static str,
        /// The result it returned.
        result: vk::Result,
    },

    /// A GPU memory allocation failed.
    #[error("GPU memory allocation for {what} failed: {reason}")]
    Allocation {
        /// What the memory was for.
        what: String,
        /// The allocator's reason.
        reason: String,
    },

    /// A request exceeds what the device supports.
    #[error("device limit exceeded: {0}")]
    Limit(String),

    /// A window was asked for but there is no display to open it on.
    #[error("no display: {0}")]
    NoDisplay(String),

    /// The simulation produced non-finite or runaway values.
    #[error("simulation diverged: {0}")]
    Diverged(String),
}

fn line_suffix(line: usize) -> String {
    if line == 0 {
        String::new()
    } else {
        format!(":{line}")
    }
}

fn vulkan_message(call: &str, result: vk::Result) -> String {
    match result {
        vk::Result::ERROR_DEVICE_LOST => format!(
            "the Vulkan device was lost ({call} returned {result:?}): the GPU or its driver failed; \
             the work in flight is gone"
        ),
        vk::Result::ERROR_OUT_OF_DEVICE_MEMORY | vk::Result::ERROR_OUT_OF_HOST_MEMORY => format!(
            "Vulkan call {call} ran out of memory ({result:?}); try a smaller --size or mesh"
        ),
        _ => format!("Vulkan call {call} failed: {result:?}"),
    }
}

fn no_device_message(rejected: &[String]) -> String {
    if rejected.is_empty() {
        "no Vulkan device found; install the package `mesa-vulkan-drivers` for the lavapipe CPU device"
            .to_string()
    } else {
        format!(
            "no usable Vulkan device: {} (the package `mesa-vulkan-drivers` provides the lavapipe CPU device)",
            rejected.join("; ")
        )
    }
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// A content error in `path` at 1-based `line` (0 when the line is unknown).
    pub fn parse(path: impl Into<PathBuf>, line: usize, reason: impl Into<String>) -> Self {
        Error::Parse {
            path: path.into(),
            line,
            reason: reason.into(),
        }
    }

    /// An invalid `field` in the file or option group `source_name`.
    pub fn field(
        source_name: impl Into<String>,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        Error::Field {
            source_name: source_name.into(),
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// Wraps a failed Vulkan call.
    pub fn vk(call: &'static str) -> impl FnOnce(vk::Result) -> Self {
        move |result| Error::Vulkan { call, result }
    }
}
