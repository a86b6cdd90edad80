//! Atomic output files: an interrupted run leaves the old file or none,
//! never half of a new one.

use std::io::Write;
use std::path::{Path, PathBuf};

/// An output file written in pieces and made visible whole: bytes go to a
/// temporary file beside the target, and [`AtomicFile::commit`] renames it
/// over the target. Dropped uncommitted, the temporary is removed. A
/// symlink is followed, so its target is replaced and the link kept. An
/// existing path that is not a regular file (`/dev/null`, a FIFO,
/// `/dev/stdout`) is written in place: a rename would replace the device
/// itself with a regular file, and there is no half-written file to avoid.
pub struct AtomicFile {
    sink: Sink,
}

enum Sink {
    Temporary {
        tmp: tempfile::NamedTempFile,
        target: PathBuf,
    },
    InPlace(std::fs::File),
}

impl AtomicFile {
    /// Opens the temporary file beside `path` (or `path` itself, in place).
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let target = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
        if std::fs::metadata(&target).is_ok_and(|m| !m.is_file()) {
            let file = std::fs::OpenOptions::new().write(true).open(&target)?;
            return Ok(Self {
                sink: Sink::InPlace(file),
            });
        }
        let dir = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let tmp = tempfile::Builder::new()
            .prefix(".stickslip-")
            .suffix(".tmp")
            .tempfile_in(dir)?;
        Ok(Self {
            sink: Sink::Temporary { tmp, target },
        })
    }

    /// Flushes the bytes to disk and puts the file in place of the target.
    pub fn commit(self) -> std::io::Result<()> {
        match self.sink {
            Sink::Temporary { tmp, target } => {
                tmp.as_file().sync_all()?;
                tmp.persist(&target).map_err(|e| e.error)?;
                Ok(())
            }
            Sink::InPlace(mut file) => file.flush(),
        }
    }

    fn file(&mut self) -> &mut std::fs::File {
        match &mut self.sink {
            Sink::Temporary { tmp, .. } => tmp.as_file_mut(),
            Sink::InPlace(file) => file,
        }
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.file().write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file().flush()
    }
}

/// Writes `bytes` to `path` whole or not at all (see [`AtomicFile`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut file = AtomicFile::create(path)?;
    file.write_all(bytes)?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.json");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "second");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }

    #[cfg(unix)]
    #[test]
    fn a_symlink_keeps_pointing_at_the_replaced_file() {
        let dir = tempfile::tempdir().unwrap();
        let (file, link) = (dir.path().join("out.json"), dir.path().join("link.json"));
        std::fs::write(&file, "old").unwrap();
        std::os::unix::fs::symlink(&file, &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "new");
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_is_written_in_place_not_replaced() {
        // Renaming over a device once turned /dev/null into a regular file;
        // a FIFO stands in for it here (mkfifo from coreutils).
        use std::os::unix::fs::FileTypeExt;
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(fifo).unwrap())
        };
        write_atomic(&fifo, b"through the pipe").unwrap();
        // The type first: a replaced FIFO would leave the reader waiting.
        assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
        assert_eq!(reader.join().unwrap(), b"through the pipe");
    }
}
