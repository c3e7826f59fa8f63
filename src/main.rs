//! The `crusher` command line: parse, run, and turn any error into one `error:` line, exit 2
//! (an argument error is clap's whole message: what is wrong, the usage and a tip, exit 2).

use std::io::Write as _;
use std::process::ExitCode;

use clap::Parser as _;

fn main() -> ExitCode {
    // A panic is a bug: say so in one line rather than with a backtrace.
    std::panic::set_hook(Box::new(|info| {
        let message = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        let location = info
            .location()
            .map(|l| format!(" at {l}"))
            .unwrap_or_default();
        eprintln!("error: internal error (a bug in crusher): {message}{location}");
    }));
    let cli = match crusher::cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            match e.kind() {
                ErrorKind::DisplayVersion => {
                    // A closed pipe (`crusher --version | head -0`) is no reason to panic.
                    let text = crusher::cli::version_text();
                    let _ = std::io::stdout().write_all(text.as_bytes());
                    return ExitCode::SUCCESS;
                }
                ErrorKind::DisplayHelp | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                    e.exit()
                }
                // An argument error is the one error printed whole: clap's message names what
                // is missing or wrong, shows the usage and suggests a near name.
                _ => {
                    let _ = e.print();
                    return ExitCode::from(2);
                }
            }
        }
    };
    init_logging(cli.verbosity());
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: the error and its causes, joined.
            let causes: Vec<String> = e.chain().skip(1).map(|c| c.to_string()).collect();
            let mut line = e.to_string();
            for cause in causes {
                if !line.contains(&cause) {
                    line.push_str(": ");
                    line.push_str(&cause);
                }
            }
            eprintln!("error: {line}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: crusher::cli::Cli) -> anyhow::Result<()> {
    crusher::cli::run(cli)?;
    Ok(())
}

fn init_logging(default_level: log::LevelFilter) {
    let mut builder = env_logger::Builder::new();
    builder
        .filter_level(log::LevelFilter::Warn)
        .filter_module("crusher", default_level)
        .format(|out, record| {
            let level = record.level().as_str().to_lowercase();
            writeln!(out, "{level}: {}", record.args())
        })
        .parse_default_env()
        .init();
}
