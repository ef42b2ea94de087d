//! Writing output files whole or not at all: into a temporary file in the destination's
//! folder, renamed over the destination only once everything is written.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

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
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    create_folder(&dir)?;
    let tmp = temp_file_in(&dir, ".part").map_err(io_err)?;
    {
        let mut w = BufWriter::new(tmp.as_file());
        write(&mut w).map_err(io_err)?;
        w.flush().map_err(io_err)?;
    }
    tmp.as_file().sync_all().map_err(io_err)?;
    tmp.persist(path).map_err(|e| io_err(e.error))?;
    Ok(())
}

/// Creates `dir` and its parents if missing; the error names the folder.
pub(crate) fn create_folder(dir: &Path) -> Result<(), EvalError> {
    std::fs::create_dir_all(dir).map_err(|e| EvalError::Io {
        path: dir.to_path_buf(),
        source: std::io::Error::new(e.kind(), format!("cannot create the folder: {e}")),
    })
}

/// A new temporary file in `dir` (`.triaid-XXXX{suffix}`), removed on drop unless
/// persisted, with the mode `File::create` gives (on unix `0o666` less the umask, cleared by
/// open(2) itself) rather than a temporary file's owner-only `0o600`, which a rename would
/// keep.
pub(crate) fn temp_file_in(dir: &Path, suffix: &str) -> std::io::Result<tempfile::NamedTempFile> {
    let mut builder = tempfile::Builder::new();
    builder.prefix(".triaid-").suffix(suffix);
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
