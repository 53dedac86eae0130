//! The `ipsf` command line. Thin: parse, dispatch, report errors.
//!
//! Exit codes: 0 success, 1 runtime error (bad data, failed I/O), 2 usage
//! error (bad flags or parameter values; clap uses 2 as well), 101 internal
//! error (a bug: a panic, reported on one line as `ipsf: internal error: ...`,
//! with a backtrace only when `RUST_BACKTRACE` is set), 130 interrupted
//! (SIGINT, SIGTERM or SIGHUP; unfinished output files are removed).
//!
//! Resource limits ([`ipsf::core::Limits`]) come from the global flags
//! `--max-megapixels` and `--max-kernel-side`, else from the environment
//! variables `IPSF_MAX_PIXELS` and `IPSF_MAX_KERNEL_SIDE`, else the built-in
//! 400 megapixels and 4097 elements per kernel side.

mod cmd;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Focus-sweep imaging with the integrated PSF.
#[derive(Parser, Debug)]
#[command(name = "ipsf", version, about, long_about = None)]
struct Cli {
    /// Refuse images larger than this many megapixels (per channel), before
    /// reading their pixels. Default: $IPSF_MAX_PIXELS (in pixels), else 400.
    #[arg(long, global = true, value_name = "MP", allow_negative_numbers = true)]
    max_megapixels: Option<f64>,
    /// Refuse kernels with a side longer than this many elements. Default:
    /// $IPSF_MAX_KERNEL_SIDE, else 4097.
    #[arg(long, global = true, value_name = "N", allow_negative_numbers = true)]
    max_kernel_side: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Compute an IPSF, pill-box or Levin kernel.
    Kernel(cmd::kernel::Args),
    /// Simulate a capture from a scene description.
    Simulate(cmd::simulate::Args),
    /// Deblur an image with a kernel.
    Deblur(Box<cmd::deblur::Args>),
    /// PSNR and SSIM of an image against a reference.
    Metrics(cmd::metrics::Args),
    /// Design quantities of a camera: blur speed, speed limits, mu map.
    Design(cmd::design::Args),
    /// Reproduce the paper's results into a folder with a report.
    Reproduce(cmd::reproduce::Args),
    /// Write a printable calibration target.
    Target(cmd::target::Args),
    /// Measure the camera's own kernel from a shot of a target.
    Calibrate(cmd::calibrate::Args),
}

/// Exit code of a panic (the same as Rust's own for a panicking main).
const EXIT_INTERNAL: u8 = 101;

/// Exit code after an interrupt: 128 + SIGINT, as shells report it.
const EXIT_INTERRUPTED: i32 = 130;

/// On SIGINT, SIGTERM or SIGHUP: deletes the temporary files of the atomic
/// writes in progress (so no hidden `.NAME.*.tmp` file survives and no
/// destination is touched), says so on one line and exits with 130.
fn install_interrupt_handler() {
    // Failing to install the handler (another one is set) leaves the default
    // behaviour: the process dies, and at worst a hidden temporary remains.
    let _ = ctrlc::set_handler(|| {
        let n = ipsf::core::io::remove_pending_temporaries();
        let files = if n == 1 { "file" } else { "files" };
        eprintln!("ipsf: interrupted; removed {n} unfinished output {files}");
        std::process::exit(EXIT_INTERRUPTED);
    });
}

/// Replaces the default panic message with one line,
/// `ipsf: internal error: MESSAGE at FILE:LINE`, and a backtrace only when
/// `RUST_BACKTRACE` asks for one. The panic still unwinds (so temporary
/// files of atomic writes are removed) and `main` exits with 101.
fn install_panic_hook() {
    std::panic::set_hook(Box::new(|info| {
        let payload = info.payload();
        let msg = payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_string());
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        eprintln!(
            "ipsf: internal error: {}{at} (please report this bug)",
            msg.replace('\n', " ")
        );
        if std::env::var_os("RUST_BACKTRACE").is_some_and(|v| v != "0") {
            eprintln!("{}", std::backtrace::Backtrace::force_capture());
        }
    }));
}

/// The process-wide limits from the flags, else the environment.
fn limits(cli: &Cli) -> anyhow::Result<ipsf::core::Limits> {
    use ipsf::core::Limits;
    let env = |name: &str| std::env::var(name).ok();
    let mut l = Limits::from_env_values(
        env(Limits::ENV_MAX_PIXELS).as_deref(),
        env(Limits::ENV_MAX_KERNEL_SIDE).as_deref(),
    )?;
    if let Some(mp) = cli.max_megapixels {
        l.max_pixels = Limits::pixels_from_megapixels("--max-megapixels", mp)?;
    }
    if let Some(n) = cli.max_kernel_side {
        if n == 0 {
            crate::usage!("--max-kernel-side must be a positive number of elements, got 0");
        }
        l.max_kernel_side = n;
    }
    Ok(l)
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let l = limits(&cli)?;
    // First and only call in the process: it cannot fail.
    let _ = ipsf::core::Limits::set_process_default(l);
    match cli.command {
        Command::Kernel(a) => cmd::kernel::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Deblur(a) => cmd::deblur::run(*a),
        Command::Metrics(a) => cmd::metrics::run(a),
        Command::Design(a) => cmd::design::run(a),
        Command::Reproduce(a) => cmd::reproduce::run(a),
        Command::Target(a) => cmd::target::run(a),
        Command::Calibrate(a) => cmd::calibrate::run(a),
    }
}

/// Help and version go to standard output as usual; a usage error becomes
/// one line, `ipsf: error: MESSAGE (see --help)`, with exit code 2.
fn clap_error(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        let _ = e.print();
        return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
    }
    // The first paragraph of clap's message (the error and, for missing
    // arguments, their list), without the tip and usage that follow.
    let text = e.render().to_string();
    let para: Vec<&str> = text
        .lines()
        .skip_while(|l| l.trim().is_empty())
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect();
    let msg = para.join(" ");
    let msg = msg.strip_prefix("error: ").unwrap_or(&msg);
    eprintln!("ipsf: error: {msg} (see --help)");
    ExitCode::from(2)
}

/// Large buffers on transparent huge pages ([`ipsf::core::alloc`]).
#[global_allocator]
static ALLOC: ipsf::core::alloc::HugePages = ipsf::core::alloc::HugePages;

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return clap_error(e),
    };
    install_panic_hook();
    install_interrupt_handler();
    // A panic anywhere (also in rayon workers, which re-raise it here) has
    // been reported by the hook; unwinding has removed temporary files.
    let Ok(result) = catch_unwind(AssertUnwindSafe(|| run(cli))) else {
        return ExitCode::from(EXIT_INTERNAL);
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let code = cmd::exit_code(&e);
            eprintln!("ipsf: error: {}", cmd::one_line(&e));
            ExitCode::from(code)
        }
    }
}

#[cfg(test)]
mod readme {
    //! Every command of the README that starts with `ipsf ` names a real
    //! subcommand and only flags that subcommand has, so a documented flag
    //! that does not exist fails the tests; commands written without
    //! optional parts (`[...]`, `a|b`, `...`) must parse whole.

    use clap::{CommandFactory, Parser};

    /// The lines of the README's code blocks (indented by four spaces or
    /// inside ``` fences) that start with `ipsf `, trailing `# comments`
    /// removed.
    fn commands(readme: &str) -> Vec<String> {
        let mut out = Vec::new();
        let mut fenced = false;
        for line in readme.lines() {
            if line.trim_start().starts_with("```") {
                fenced = !fenced;
                continue;
            }
            let code = if fenced {
                line.trim_start()
            } else if let Some(rest) = line.strip_prefix("    ") {
                rest.trim_start()
            } else {
                continue;
            };
            // `ipsf design: FILE` and the like are a command's output.
            let is_output = code
                .split_whitespace()
                .nth(1)
                .is_some_and(|w| w.ends_with(':'));
            if let Some(cmd) = code.strip_prefix("ipsf ").filter(|_| !is_output) {
                let cmd = cmd.split(" # ").next().unwrap_or(cmd).trim();
                out.push(format!("ipsf {cmd}"));
            }
        }
        out
    }

    #[test]
    fn readme_commands_use_only_existing_flags() {
        let readme = include_str!("../README.md");
        let cmds = commands(readme);
        assert!(cmds.len() >= 12, "found only {} commands", cmds.len());
        let cli = super::Cli::command();
        let globals: Vec<String> = cli
            .get_arguments()
            .filter_map(|a| a.get_long().map(str::to_string))
            .collect();
        for cmd in &cmds {
            let words: Vec<&str> = cmd.split_whitespace().collect();
            let sub_name = words[1];
            let sub = cli
                .find_subcommand(sub_name)
                .unwrap_or_else(|| panic!("README: `{cmd}`: no subcommand `{sub_name}`"));
            let flags: Vec<String> = sub
                .get_arguments()
                .filter_map(|a| a.get_long().map(str::to_string))
                .chain(globals.iter().cloned())
                .chain(["help".to_string()])
                .collect();
            for w in &words[2..] {
                let w = w.trim_matches(|c| c == '[' || c == ']' || c == '(' || c == ')');
                for part in w.split('|') {
                    if let Some(flag) = part.strip_prefix("--") {
                        let flag = flag.split('=').next().unwrap_or(flag);
                        assert!(
                            flags.iter().any(|f| f == flag),
                            "README: `{cmd}`: `ipsf {sub_name}` has no flag --{flag}"
                        );
                    }
                }
            }
            let optional = cmd.contains('[') || cmd.contains('|') || cmd.contains("...");
            if !optional {
                if let Err(e) = super::Cli::try_parse_from(&words) {
                    panic!("README: `{cmd}` does not parse: {e}");
                }
            }
        }
    }
}
