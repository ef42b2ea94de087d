//! Writing output files whole or not at all: into a temporary file next to the destination
//! (`NAME.XXXXXX.part`, visible, so that a large one left by a crash is easy to find), renamed
//! over the destination only once everything is written and removed on every error.
//!
//! The temporary files being written are also listed ([`remove_partial_files`]), so that an
//! interrupt handler (the CLI's Ctrl-C) can remove them before the process exits: a signal
//! ends the process without running the destructors that would.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::EvalError;

/// Writes `path` through `write`, atomically: a reader (or a crash) never sees a half-written
/// file, and on error the destination is left as it was. Creates the parent folder.
///
/// The file gets the mode [`std::fs::File::create`] would give a new file (on unix
/// `0o666` less the process's umask), not the owner-only mode of a temporary file.
pub fn write_atomically<F>(path: &Path, write: F) -> Result<(), EvalError>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let io_err = |source: std::io::Error| EvalError::Io {
        path: path.to_path_buf(),
        source,
    };
    if is_stream(path) {
        // A device or a pipe (`/dev/null`, `/dev/stdout`, a FIFO) is written in place: a
        // rename would replace the device node by a regular file.
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(io_err)?;
        let mut w = BufWriter::new(f);
        write(&mut w).map_err(io_err)?;
        return w.flush().map_err(io_err);
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    create_folder(&dir)?;
    let tmp = temp_file_for(path, &dir, ".part").map_err(io_err)?;
    let listed = Listed::new(tmp.path());
    {
        let mut w = BufWriter::new(tmp.as_file());
        write(&mut w).map_err(io_err)?;
        w.flush().map_err(io_err)?;
    }
    tmp.as_file().sync_all().map_err(io_err)?;
    // Renamed with the list locked, so that an interrupt removes either the temporary file
    // or nothing (never the finished output).
    let _guard = listed.finish();
    tmp.persist(path).map_err(|e| io_err(e.error))?;
    Ok(())
}

/// Whether `path` names something other than a regular file or a folder that exists (a
/// device such as `/dev/null`, a pipe, a socket): written in place, never renamed over.
pub(crate) fn is_stream(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// Temporary files being written now (see [`remove_partial_files`]).
static PARTIAL: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn partial() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    PARTIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// A temporary file's entry in [`PARTIAL`], taken out when dropped (on error the temporary
/// file's own destructor removes the file).
struct Listed(PathBuf);

impl Listed {
    fn new(path: &Path) -> Self {
        partial().push(path.to_path_buf());
        Self(path.to_path_buf())
    }

    /// Takes the entry out and keeps the list locked until the guard is dropped.
    fn finish(self) -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
        let mut list = partial();
        list.retain(|p| p != &self.0);
        std::mem::forget(self);
        list
    }
}

impl Drop for Listed {
    fn drop(&mut self) {
        partial().retain(|p| p != &self.0);
    }
}

/// Removes every temporary file being written now and returns their paths: for an interrupt
/// handler that then exits the process (the writers' own cleanup never runs then). Later
/// renames of those files fail, so call it only on the way out.
pub fn remove_partial_files() -> Vec<PathBuf> {
    let list = partial();
    for p in list.iter() {
        let _ = std::fs::remove_file(p);
    }
    list.clone()
}

/// Creates `dir` and its parents if missing; the error names the folder.
pub(crate) fn create_folder(dir: &Path) -> Result<(), EvalError> {
    std::fs::create_dir_all(dir).map_err(|e| EvalError::Io {
        path: dir.to_path_buf(),
        source: std::io::Error::new(e.kind(), format!("cannot create the folder: {e}")),
    })
}

/// A new temporary file in `dir` for the output `path`: `NAME.XXXXXX{suffix}` with NAME the
/// output's file name (visible, beside the output), removed on drop unless persisted, with the
/// mode `File::create` gives (on unix `0o666` less the umask, cleared by
/// open(2) itself) rather than a temporary file's owner-only `0o600`, which a rename would
/// keep.
pub(crate) fn temp_file_for(
    path: &Path,
    dir: &Path,
    suffix: &str,
) -> std::io::Result<tempfile::NamedTempFile> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "triaid".into());
    let mut builder = tempfile::Builder::new();
    let prefix = format!("{name}.");
    builder.prefix(&prefix).suffix(suffix);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    builder.tempfile_in(dir)
}

/// Writes `bytes` to `path` atomically (see [`write_atomically`]).
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), EvalError> {
    write_atomically(path, |w| w.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A special file is never renamed over: a socket (the one special file the standard
    /// library can make) stays a socket whether or not it can be written.
    #[cfg(unix)]
    #[test]
    fn a_special_file_is_written_in_place_not_replaced() {
        use std::os::unix::fs::FileTypeExt;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sock");
        let _listener = std::os::unix::net::UnixListener::bind(&p).unwrap();
        assert!(is_stream(&p));
        // Opening a socket for writing fails: an error, and the socket is still there.
        assert!(write_bytes(&p, b"x").is_err());
        assert!(std::fs::metadata(&p).unwrap().file_type().is_socket());
        // Regular files and missing paths go through the temporary file.
        assert!(!is_stream(&dir.path().join("missing.csv")));
        write_bytes(&dir.path().join("plain.csv"), b"x").unwrap();
        assert!(!is_stream(&dir.path().join("plain.csv")));
    }

    #[test]
    fn failed_write_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.csv");
        let r = write_atomically(&p, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("boom"))
        });
        assert!(r.is_err());
        assert!(!p.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        write_bytes(&p, b"whole").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"whole");
    }

    #[test]
    fn the_temporary_file_is_visible_beside_the_output_and_listed_while_written() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.csv");
        let mut seen = Vec::new();
        write_atomically(&p, |w| {
            w.write_all(b"x")?;
            for e in std::fs::read_dir(dir.path())? {
                seen.push(e?.path());
            }
            Ok(())
        })
        .unwrap();
        let [tmp] = seen.as_slice() else {
            panic!("one temporary file: {seen:?}")
        };
        let name = tmp.file_name().unwrap().to_str().unwrap();
        assert!(
            name.starts_with("out.csv.") && name.ends_with(".part"),
            "{name}"
        );
        // Listed while written (for the interrupt handler), no longer once renamed.
        assert!(!partial().contains(tmp));
        let r = write_atomically(&p, |_| {
            assert!(partial().iter().any(|q| q.parent() == Some(dir.path())));
            Err(std::io::Error::other("boom"))
        });
        assert!(r.is_err());
        assert!(!partial().iter().any(|q| q.parent() == Some(dir.path())));
        assert_eq!(
            std::fs::read(&p).unwrap(),
            b"x",
            "the output is left as it was"
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[cfg(unix)]
    #[test]
    fn output_gets_the_mode_of_file_create() {
        use std::os::unix::fs::PermissionsExt;
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o7777;
        let dir = tempfile::tempdir().unwrap();
        // The reference: what `File::create` gives under this process's umask.
        let reference = dir.path().join("reference");
        std::fs::File::create(&reference).unwrap();
        let expected = mode(&reference);
        assert_eq!(
            expected & !0o666,
            0,
            "File::create never sets x or special bits"
        );
        let p = dir.path().join("out.csv");
        write_bytes(&p, b"whole").unwrap();
        assert_eq!(mode(&p), expected, "new file: {:o}", mode(&p));
        // Replacing an existing file gives the same mode again.
        write_bytes(&p, b"again").unwrap();
        assert_eq!(mode(&p), expected);
        let nested = dir.path().join("sub/out.csv");
        write_bytes(&nested, b"x").unwrap();
        assert_eq!(mode(&nested), expected);
    }
}
