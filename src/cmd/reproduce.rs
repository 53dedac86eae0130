//! `ipsf reproduce`.

use std::path::PathBuf;

use ipsf::experiments::{Scale, Settings, reproduce};

/// Arguments of `ipsf reproduce`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output folder (created if missing; files of the same names are
    /// replaced).
    #[arg(long, default_value = "out/reproduce")]
    pub out: PathBuf,
    /// Paper-sized images and finer sampling (takes several minutes).
    #[arg(long, conflicts_with = "quick")]
    pub full: bool,
    /// Tiny images and coarse sampling, for tests (a few seconds).
    #[arg(long, hide = true)]
    pub quick: bool,
}

/// Runs `ipsf reproduce`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let scale = if args.full {
        Scale::Full
    } else if args.quick {
        Scale::Quick
    } else {
        Scale::Default
    };
    let bar = crate::cmd::progress::bar(
        0,
        "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {msg}",
    );
    let progress = crate::cmd::progress::Reproduce(bar);
    let summary = reproduce(&args.out, Settings::new(scale), &progress);
    progress.0.finish_and_clear();
    let summary = summary?;
    println!(
        "wrote {} ({} figures) in {:.1} s",
        summary.report.display(),
        summary.sections.len(),
        summary.elapsed.as_secs_f64()
    );
    for (name, d) in &summary.timings {
        eprintln!("  {:>6.1} s  {name}", d.as_secs_f64());
    }
    let mut verdicts = [0usize; 3];
    for c in summary.sections.iter().flat_map(|s| &s.claims) {
        verdicts[match c.verdict {
            ipsf::experiments::report::Verdict::Confirmed => 0,
            ipsf::experiments::report::Verdict::Partly => 1,
            ipsf::experiments::report::Verdict::NotConfirmed => 2,
        }] += 1;
    }
    println!(
        "claims of the paper: {} confirmed, {} partly, {} not confirmed (see the report)",
        verdicts[0], verdicts[1], verdicts[2]
    );
    Ok(())
}
