//! Atomic file output: write a temporary file in the destination's folder,
//! flush it to disk, then rename it over the destination.
//!
//! A rename within one folder is atomic on POSIX file systems, so a reader
//! (or a later run) sees either the old file or the complete new one, never
//! a partial file. If writing fails, the temporary file is removed and an
//! existing destination is left untouched. If the process is killed part
//! way, what remains is a hidden `.<name>.<random>.tmp` file beside the
//! destination, never a truncated destination; a program that catches the
//! interrupt (the `ipsf` binary does, for SIGINT, SIGTERM and SIGHUP) calls
//! [`remove_pending_temporaries`] before it exits, so none remains then.

use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use tempfile::NamedTempFile;

use crate::{Error, Result};

/// The writer handed to the closure of [`write_atomic`]: a buffered
/// temporary file in the destination's folder. It implements [`Write`] and
/// [`Seek`] (TIFF encoders need to seek).
pub struct AtomicWriter {
    inner: BufWriter<NamedTempFile>,
}

impl Write for AtomicWriter {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.inner.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.inner.write_all(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

impl Seek for AtomicWriter {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.inner.seek(pos)
    }
}

/// The temporary files of the atomic writes now in progress, in any thread.
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Registers a temporary file in [`PENDING`] for as long as it lives.
struct Pending(PathBuf);

impl Pending {
    fn new(path: &Path) -> Self {
        let mut list = PENDING.lock().unwrap_or_else(|e| e.into_inner());
        list.push(path.to_path_buf());
        Pending(path.to_path_buf())
    }
}

impl Drop for Pending {
    fn drop(&mut self) {
        let mut list = PENDING.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(i) = list.iter().position(|p| *p == self.0) {
            list.swap_remove(i);
        }
    }
}

/// Deletes the temporary files of every atomic write still in progress and
/// returns how many it deleted. For an interrupt handler that is about to end
/// the process: the writes in progress then fail (their rename finds no
/// file) and no destination is touched.
pub fn remove_pending_temporaries() -> usize {
    let list = PENDING.lock().unwrap_or_else(|e| e.into_inner());
    list.iter()
        .filter(|p| std::fs::remove_file(p).is_ok())
        .count()
}

/// Writes the file `path` atomically with the bytes that `write` produces.
///
/// The closure writes into a temporary file created in the same folder as
/// `path`; when it returns `Ok`, the data are flushed and `fsync`ed, and the
/// temporary file is renamed to `path` (replacing an existing file, whose
/// permissions are kept; a new file gets the usual `0o666 & !umask`).
/// When the closure (or any later step) fails, the temporary file is
/// deleted and an existing `path` is unchanged.
///
/// The folder of `path` must exist; it is not created.
///
/// # Errors
/// [`Error::Io`] naming `path` when the folder does not exist or is not
/// writable, when `path` is a directory, when the closure fails, or when
/// flushing or renaming fails.
pub fn write_atomic<F>(path: impl AsRef<Path>, write: F) -> Result<()>
where
    F: FnOnce(&mut AtomicWriter) -> io::Result<()>,
{
    let path = path.as_ref();
    let name = path.file_name().ok_or_else(|| {
        Error::io(
            path,
            io::Error::new(io::ErrorKind::InvalidInput, "not a file path"),
        )
    })?;
    let dir: PathBuf = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let existing = std::fs::metadata(path).ok();
    if existing.as_ref().is_some_and(|m| m.is_dir()) {
        return Err(Error::io(
            path,
            io::Error::new(io::ErrorKind::IsADirectory, "is a directory"),
        ));
    }

    let mut prefix = std::ffi::OsString::from(".");
    prefix.push(name);
    prefix.push(".");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // The mode a plain `File::create` would give; the umask applies.
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let tmp = builder.tempfile_in(&dir).map_err(|e| {
        Error::io(
            path,
            io::Error::new(
                e.kind(),
                format!(
                    "cannot create a temporary file in folder '{}': {e}",
                    dir.display()
                ),
            ),
        )
    })?;

    // Dropped after the rename (or the failure), so the interrupt handler
    // never misses a temporary file that exists.
    let _pending = Pending::new(tmp.path());
    let mut writer = AtomicWriter {
        inner: BufWriter::new(tmp),
    };
    write(&mut writer).map_err(|e| Error::io(path, e))?;
    let tmp = writer
        .inner
        .into_inner()
        .map_err(|e| Error::io(path, e.into_error()))?;
    tmp.as_file().sync_all().map_err(|e| Error::io(path, e))?;
    if let Some(meta) = existing {
        // Keep the permissions of the file being replaced.
        std::fs::set_permissions(tmp.path(), meta.permissions()).map_err(|e| Error::io(path, e))?;
    }
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    // Make the rename itself durable. Some file systems cannot sync a
    // folder; the data are already safe, so a failure here is ignored.
    if let Ok(d) = File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically; see [`write_atomic`].
///
/// # Errors
/// As [`write_atomic`].
pub fn write_bytes_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| w.write_all(bytes))
}

/// Writes `text` to `path` atomically; see [`write_atomic`].
///
/// # Errors
/// As [`write_atomic`].
pub fn write_text_atomic(path: impl AsRef<Path>, text: &str) -> Result<()> {
    write_bytes_atomic(path, text.as_bytes())
}

/// Writes `value` as pretty-printed JSON (one object, ending in a newline)
/// to `path` atomically; see [`write_atomic`].
///
/// # Errors
/// As [`write_atomic`]; serialisation failures (a map with non-string
/// keys) are reported as [`Error::Io`] naming `path`.
pub fn write_json_atomic<T: serde::Serialize + ?Sized>(
    path: impl AsRef<Path>,
    value: &T,
) -> Result<()> {
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value).map_err(io::Error::other)?;
        w.write_all(b"\n")
    })
}

/// Refuses to write `output` when it is the same file as `input` (compared
/// after resolving links and relative paths), so a command cannot overwrite
/// its own input.
///
/// # Errors
/// [`Error::Invalid`] naming `output` when both name one existing file.
pub fn ensure_distinct(input: impl AsRef<Path>, output: impl AsRef<Path>) -> Result<()> {
    let (input, output) = (input.as_ref(), output.as_ref());
    if let (Ok(a), Ok(b)) = (input.canonicalize(), output.canonicalize())
        && a == b
    {
        return Err(Error::invalid(
            output.display().to_string(),
            format!(
                "the output is the input file '{}'; choose another output path",
                input.display()
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names_in(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_new_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_bytes_atomic(&p, b"hello").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"hello");
        assert_eq!(names_in(dir.path()), vec!["a.txt"]);
    }

    #[test]
    fn replaces_existing_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        std::fs::write(&p, b"old contents that are longer").unwrap();
        write_bytes_atomic(&p, b"new").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
        assert_eq!(names_in(dir.path()), vec!["a.txt"]);
    }

    #[test]
    fn failing_writer_leaves_old_file_and_no_temp_files() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        std::fs::write(&p, b"old").unwrap();
        let err = write_atomic(&p, |w| {
            // Write more than the buffer holds so part of it reaches the
            // temporary file before the failure.
            w.write_all(&vec![7u8; 100_000])?;
            Err(io::Error::other("encoder failed"))
        })
        .unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("a.txt") && msg.contains("encoder failed"),
            "{msg}"
        );
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(names_in(dir.path()), vec!["a.txt"]);
    }

    #[test]
    fn failing_writer_creates_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("new.bin");
        assert!(write_atomic(&p, |_| Err(io::Error::other("no"))).is_err());
        assert!(names_in(dir.path()).is_empty());
    }

    #[test]
    fn missing_folder_is_an_error_naming_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("no-such-dir").join("x.npy");
        let msg = write_bytes_atomic(&p, b"x").unwrap_err().to_string();
        assert!(
            msg.contains("x.npy") && msg.contains("no-such-dir"),
            "{msg}"
        );
    }

    #[test]
    fn directory_destination_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let msg = write_bytes_atomic(dir.path(), b"x")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("directory"), "{msg}");
    }

    #[cfg(unix)]
    #[test]
    fn keeps_permissions_of_replaced_file() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        std::fs::write(&p, b"old").unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o640)).unwrap();
        write_bytes_atomic(&p, b"new").unwrap();
        let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o640);
    }

    #[test]
    fn json_and_text() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.json");
        write_json_atomic(&p, &serde_json::json!({"seed": 7, "mu_max": 0.5})).unwrap();
        let back: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        assert_eq!(back["seed"], 7);
        assert_eq!(back["mu_max"], 0.5);
        assert!(std::fs::read_to_string(&p).unwrap().ends_with("}\n"));
        let t = dir.path().join("a.csv");
        write_text_atomic(&t, "mu,psnr\n0,30\n").unwrap();
        assert_eq!(std::fs::read_to_string(&t).unwrap(), "mu,psnr\n0,30\n");
    }

    #[test]
    fn same_file_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        std::fs::write(&p, b"x").unwrap();
        let alias = dir.path().join(".").join("a.txt");
        assert!(ensure_distinct(&p, &alias).is_err());
        assert!(ensure_distinct(&p, dir.path().join("b.txt")).is_ok());
    }
}
