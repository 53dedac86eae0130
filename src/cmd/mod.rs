//! One module per subcommand. Each has `Args` (clap) and `run`.

pub mod calibrate;
pub mod deblur;
pub mod design;
pub mod kernel;
pub mod metrics;
pub mod progress;
pub mod reproduce;
pub mod simulate;
pub mod target;

/// An error in the command's arguments or parameter values (exit code 2),
/// as opposed to a failure while running (exit code 1).
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// Returns early with a [`UsageError`].
#[macro_export]
macro_rules! usage {
    ($($arg:tt)*) => {
        return Err(anyhow::Error::new($crate::cmd::UsageError(format!($($arg)*))))
    };
}

/// Exit code for an error: 2 for usage errors and invalid parameters, else 1.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    if e.downcast_ref::<UsageError>().is_some() {
        return 2;
    }
    if let Some(ipsf::core::Error::Invalid { .. }) = e.downcast_ref::<ipsf::core::Error>() {
        return 2;
    }
    1
}

/// The error and its causes on one line, `outer: inner: ...`, without repeats.
pub fn one_line(e: &anyhow::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    for cause in e.chain() {
        let s = cause.to_string().replace('\n', " ");
        if !parts.iter().any(|p| p.contains(&s)) {
            parts.push(s);
        }
    }
    parts.join(": ")
}
