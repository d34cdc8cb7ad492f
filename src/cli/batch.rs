//! `handover batch MANIFEST.toml`: every take of a manifest through the one shot, in parallel,
//! skipping takes that are up to date, one shard of them for a farm's scheduler; a line per
//! take (prefixed with its name) as it ends, a progress line on a terminal, and the report.

use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

use indicatif::{ProgressBar, ProgressStyle};

use super::out::{StdoutError, outln};
use crate::ops::batch::{
    BatchReport, Counts, Manifest, RunOptions, Shard, Status, TakeReport, default_jobs, run as run_batch,
};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The manifest (TOML: `[defaults]` and `[[take]]` tables; see docs/cli.md).
    pub manifest: PathBuf,
    /// Takes run at once (default: the cores).
    #[arg(long, value_parser = jobs)]
    pub jobs: Option<usize>,
    /// Run only the takes whose index (0-based, in manifest order) modulo N is I − 1.
    #[arg(long, value_name = "I/N", value_parser = shard)]
    pub shard: Option<Shard>,
    /// Redo takes whose output is up to date.
    #[arg(long)]
    pub force: bool,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

fn jobs(s: &str) -> Result<usize, String> {
    match super::args::whole::<usize>(s)? {
        0 => Err("wants at least 1".into()),
        n => Ok(n),
    }
}

fn shard(s: &str) -> Result<Shard, String> {
    Shard::parse(s).map_err(|e| e.to_string())
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let manifest = Manifest::load(&args.manifest)?;
    let opts =
        RunOptions { jobs: args.jobs.unwrap_or_else(default_jobs), shard: args.shard, force: args.force };
    let total = manifest.takes.iter().filter(|t| opts.shard.is_none_or(|s| s.holds(t.index))).count();
    let pb = progress_line(total, args.json);
    let failed_write: Mutex<Option<StdoutError>> = Mutex::new(None);
    let on_take = |t: &TakeReport, c: Counts| {
        if !args.json {
            let line = pb.suspend(|| {
                outln!("{}", take_line(t))?;
                t.figures.warnings.iter().try_for_each(|w| outln!("[{}]   warning: {w}", t.name))
            });
            if let Err(e) = line {
                failed_write.lock().unwrap_or_else(|e| e.into_inner()).get_or_insert(e);
            }
        }
        pb.set_message(counts_label(c));
        pb.inc(1);
    };
    let cancel = AtomicBool::new(false);
    let report = run_batch(&manifest, &opts, &cancel, &on_take);
    pb.finish_and_clear();
    if let Some(e) = failed_write.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e.into());
    }
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?)?;
    } else {
        print_report(&report)?;
    }
    if report.failed > 0 {
        let names: Vec<&str> =
            report.takes.iter().filter(|t| t.status == Status::Failed).map(|t| t.name.as_str()).collect();
        anyhow::bail!("{} of {} takes failed: {}", report.failed, report.takes.len(), names.join(", "));
    }
    Ok(())
}

/// The progress line on standard error (hidden with `--json` and where it is not a terminal).
fn progress_line(total: usize, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total as u64);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed_precise}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_message(counts_label(Counts { left: total, ..Counts::default() }));
    pb
}

fn counts_label(c: Counts) -> String {
    format!("{} done, {} failed, {} left", c.done, c.failed, c.left)
}

/// A take's line as it ends, prefixed with its name.
fn take_line(t: &TakeReport) -> String {
    let f = &t.figures;
    let figures = || {
        let mut v = Vec::new();
        v.extend(f.frames.map(|n| format!("{n} frames")));
        v.extend(f.error_mm_mean.map(|e| format!("error {e:.2} mm")));
        v.extend(f.residual_mm_mean.map(|r| format!("residual {r:.2} mm")));
        v.join(", ")
    };
    match t.status {
        Status::Ok => format!(
            "[{}] ok in {:.1} s: {}; wrote {}",
            t.name,
            f.seconds,
            figures(),
            crate::names::path(&t.out)
        ),
        Status::UpToDate => {
            format!("[{}] up to date: {} ({})", t.name, crate::names::path(&t.out), figures())
        }
        Status::Failed => format!("[{}] failed: {}", t.name, t.error.as_deref().unwrap_or("no message")),
    }
}

/// The report as a table: each take's status and figures, or its error line.
fn print_report(r: &BatchReport) -> anyhow::Result<()> {
    let w = r.takes.iter().map(|t| t.name.chars().count()).max().unwrap_or(4).max(4);
    outln!(
        "{:<w$}  {:<10}  {:>6}  {:>8}  {:>11}  {:>7}  output or error",
        "take",
        "status",
        "frames",
        "error mm",
        "residual mm",
        "seconds"
    )?;
    let opt = |x: Option<String>| x.unwrap_or_else(|| "-".into());
    for t in &r.takes {
        let f = &t.figures;
        let status = match t.status {
            Status::Ok => "ok",
            Status::Failed => "failed",
            Status::UpToDate => "up to date",
        };
        let last = match &t.error {
            Some(e) => e.clone(),
            None => crate::names::path(&t.out).to_string(),
        };
        outln!(
            "{:<w$}  {status:<10}  {:>6}  {:>8}  {:>11}  {:>7.1}  {last}",
            t.name,
            opt(f.frames.map(|n| n.to_string())),
            opt(f.error_mm_mean.map(|e| format!("{e:.2}"))),
            opt(f.residual_mm_mean.map(|e| format!("{e:.2}"))),
            f.seconds
        )?;
    }
    let shard = r.shard.map(|s| format!(" (shard {}/{})", s.index, s.count)).unwrap_or_default();
    outln!(
        "{} takes{shard}: {} ok, {} failed, {} up to date, in {:.1} s",
        r.takes.len(),
        r.ok,
        r.failed,
        r.up_to_date,
        r.seconds
    )?;
    Ok(())
}
