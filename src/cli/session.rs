//! What every subcommand runs in: the device options and the [`Session`] that opens the GPU on
//! first use, the progress spinner, and writing to standard output.

use std::sync::Arc;

use clap::Args;

use crate::gpu::{Context, ContextDesc};
use crate::{Error, Result};

/// Options for the Vulkan device.
#[derive(Debug, Clone, Args)]
pub struct GpuArgs {
    /// Enable the Khronos validation layer with synchronisation validation; every message goes
    /// to the log (also on with CRUSHER_VALIDATE=1).
    #[arg(long, global = true)]
    pub validate: bool,
    /// Use the first Vulkan device whose name contains this text (case-insensitive).
    #[arg(long, global = true, value_name = "SUBSTRING")]
    pub device: Option<String>,
}

/// The GPU a command runs on, opened on first use so that bad input fails before any device
/// work (and fails the same way on machines without a GPU).
pub struct Session {
    gpu: GpuArgs,
    context: std::sync::OnceLock<Arc<Context>>,
}

impl Session {
    /// A session that opens its device on first use.
    #[must_use]
    pub fn new(gpu: GpuArgs) -> Self {
        Self {
            gpu,
            context: std::sync::OnceLock::new(),
        }
    }

    /// A session on an already open context (tests use this to count validation messages).
    pub fn with_context(ctx: Arc<Context>) -> Self {
        let session = Self::new(GpuArgs {
            validate: ctx.validation_enabled(),
            device: None,
        });
        let _ = session.context.set(ctx);
        session
    }

    /// The Vulkan context if a command has opened it.
    pub fn opened_context(&self) -> Option<&Arc<Context>> {
        self.context.get()
    }

    /// The Vulkan context, opened now if it is not yet.
    pub fn context(&self) -> Result<&Arc<Context>> {
        if let Some(ctx) = self.context.get() {
            return Ok(ctx);
        }
        let ctx = Context::new(&ContextDesc::from_env(
            self.gpu.validate,
            self.gpu.device.clone(),
        )?)?;
        Ok(self.context.get_or_init(|| ctx))
    }

    /// Opens the device with a window's surface extensions (and the swapchain); fails if a
    /// context without them is already open.
    #[cfg(feature = "view")]
    pub fn context_with_window(
        &self,
        extensions: Vec<&'static std::ffi::CStr>,
    ) -> Result<&Arc<Context>> {
        if self.context.get().is_some() {
            return Err(Error::Invalid(
                "the Vulkan device was opened before the window".into(),
            ));
        }
        let mut desc = ContextDesc::from_env(self.gpu.validate, self.gpu.device.clone())?;
        desc.window_extensions = extensions;
        let ctx = Context::new(&desc)?;
        Ok(self.context.get_or_init(|| ctx))
    }
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("gpu", &self.gpu)
            .finish_non_exhaustive()
    }
}

/// A spinner on stderr saying `message` while a long step runs (clear it before printing to
/// stdout). Hidden with `-q` and wherever stderr is not a terminal, so pipes and logs stay
/// clean.
pub(crate) fn spinner(quiet: bool, message: String) -> indicatif::ProgressBar {
    // Off a terminal no ticker thread either: it would wake through timed runs for nothing.
    if quiet || !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        return indicatif::ProgressBar::hidden();
    }
    let spinner = indicatif::ProgressBar::new_spinner().with_message(message);
    spinner.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    spinner.enable_steady_tick(std::time::Duration::from_millis(120));
    spinner
}

/// Writes `bytes` to standard output; a closed pipe (`crusher man | head`) is an error, not
/// a panic.
pub(crate) fn print_stdout(bytes: &[u8]) -> Result<()> {
    use std::io::Write as _;
    let mut stdout = std::io::stdout().lock();
    stdout
        .write_all(bytes)
        .and_then(|()| stdout.flush())
        .map_err(|e| Error::io("standard output", e))
}
