//! The `handover` binary: a subcommand runs on the command line; none opens the desktop app.

use handover::cli;

fn main() -> std::process::ExitCode {
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any thread starts; resets one signal action.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    #[cfg(feature = "gpu")]
    // SAFETY: first thing in main, before any thread starts
    unsafe {
        handover::gpu::quiet_vulkan_without_session();
    }
    let args = cli::parse();
    let result = match args.command {
        Some(cmd) => {
            cli::remove_temps_on_interrupt();
            cli::run(cmd)
        }
        None => open_app(args.files),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // the reader of our output went away: nothing to say (unix ends at SIGPIPE before this)
        Err(e) if e.downcast_ref::<cli::out::StdoutError>().is_some_and(|s| s.is_broken_pipe()) => {
            std::process::ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(feature = "gui")]
fn open_app(files: Vec<std::path::PathBuf>) -> anyhow::Result<()> {
    handover::app::run(files)
}

#[cfg(not(feature = "gui"))]
fn open_app(_files: Vec<std::path::PathBuf>) -> anyhow::Result<()> {
    anyhow::bail!("this build has no desktop app (built without the `gui` feature); run `handover --help`")
}
