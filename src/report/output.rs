//! Atomic output files: an interrupted run leaves the old file or none,
//! never half of a new one.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

/// An output file written in pieces and made visible whole: bytes go to a
/// temporary file beside the target, and [`AtomicFile::commit`] renames it
/// over the target. Dropped uncommitted, the temporary is removed, and
/// after [`AtomicFile::remove_temporaries_on_signals`] so it is on SIGINT, SIGTERM and
/// SIGHUP (SIGKILL cannot be caught: it leaves `.stickslip-*.tmp` beside
/// the target). A new file gets the mode `0666` less the umask, as any
/// file a program creates; a replaced file keeps its mode. A symlink is
/// followed, dangling or not, so its target is written and the link kept.
/// An existing path that is not a regular file (`/dev/null`, a FIFO,
/// `/dev/stdout`) is written in place: a rename would replace the device
/// itself with a regular file, and there is no half-written file to avoid.
pub struct AtomicFile {
    sink: Sink,
}

enum Sink {
    Temporary {
        tmp: tempfile::NamedTempFile,
        target: PathBuf,
        _live: Live,
    },
    InPlace(std::fs::File),
}

/// Most symlinks followed from an output path, as the kernel's own limit.
const MAX_LINKS: usize = 40;

impl AtomicFile {
    /// Opens the temporary file beside `path`'s target (or the target itself, in place).
    pub fn create(path: &Path) -> std::io::Result<Self> {
        // Asked of the kernel first: `/dev/stdout` on a pipe links to
        // `pipe:[N]`, which exists only as what the kernel resolves, not as
        // a path that following the links by hand would find.
        if std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
            return Self::in_place(path);
        }
        let target = follow_links(path)?;
        let existing = std::fs::metadata(&target).ok();
        if existing.as_ref().is_some_and(|m| !m.is_file()) {
            return Self::in_place(&target);
        }
        let dir = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let mut builder = tempfile::Builder::new();
        builder.prefix(".stickslip-").suffix(".tmp");
        #[cfg(unix)]
        {
            // Created with 0666, so the umask applies as to any new file
            // (tempfile's default is 0600, for secrets).
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o666));
        }
        let mut registry = live();
        let tmp = builder.tempfile_in(dir)?;
        if let Some(m) = existing {
            tmp.as_file().set_permissions(m.permissions())?;
        }
        registry.push(tmp.path().to_path_buf());
        let live = Live(tmp.path().to_path_buf());
        Ok(Self {
            sink: Sink::Temporary {
                tmp,
                target,
                _live: live,
            },
        })
    }

    fn in_place(path: &Path) -> std::io::Result<Self> {
        let file = std::fs::OpenOptions::new().write(true).open(path)?;
        Ok(Self {
            sink: Sink::InPlace(file),
        })
    }

    /// Flushes the bytes to disk and puts the file in place of the target.
    pub fn commit(self) -> std::io::Result<()> {
        match self.sink {
            Sink::Temporary { tmp, target, _live } => {
                tmp.as_file().sync_all()?;
                // Under the registry's lock, so a signal's cleanup sees the
                // temporary either before the rename or not at all.
                let _registry = live();
                tmp.persist(&target).map_err(|e| e.error)?;
                drop(_registry);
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

/// `path` with every symlink at its end followed, even to a target that
/// does not exist yet (which is then created, and the link kept).
fn follow_links(path: &Path) -> std::io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let next = std::fs::read_link(&p)?;
                p = match p.parent() {
                    Some(dir) if next.is_relative() => dir.join(next),
                    _ => next,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(std::io::Error::other(format!(
        "{}: more than {MAX_LINKS} symbolic links in a row",
        path.display()
    )))
}

/// The temporaries not yet committed or removed, for the signal handler.
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn live() -> MutexGuard<'static, Vec<PathBuf>> {
    LIVE.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A temporary's entry in [`LIVE`], removed with it.
struct Live(PathBuf);

impl Drop for Live {
    fn drop(&mut self) {
        live().retain(|p| p != &self.0);
    }
}

impl AtomicFile {
    /// Removes every uncommitted temporary when SIGINT, SIGTERM or SIGHUP
    /// arrives, then ends the process by that signal (exit status 128 + n,
    /// as the shell expects of an interrupted program). For the binary: a
    /// library that installed handlers on its own would take them from its
    /// caller. With the `cli` feature (the default), which brings `signal-hook`.
    #[cfg(all(unix, feature = "cli"))]
    pub fn remove_temporaries_on_signals() -> std::io::Result<()> {
        use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
        let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])?;
        std::thread::Builder::new()
            .name("stickslip-signals".into())
            .spawn(move || {
                if let Some(signal) = signals.forever().next() {
                    let registry = live();
                    for path in registry.iter() {
                        let _ = std::fs::remove_file(path);
                    }
                    // Dies by the signal itself, so a shell loop sees an interrupt.
                    let _ = signal_hook::low_level::emulate_default_handler(signal);
                    std::process::exit(128 + signal);
                }
            })?;
        Ok(())
    }

    /// Does nothing where there are no Unix signals.
    #[cfg(all(not(unix), feature = "cli"))]
    pub fn remove_temporaries_on_signals() -> std::io::Result<()> {
        Ok(())
    }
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

    /// The process's umask, from the kernel's report of it.
    #[cfg(target_os = "linux")]
    fn umask() -> u32 {
        let status = std::fs::read_to_string("/proc/self/status").unwrap();
        let line = status.lines().find(|l| l.starts_with("Umask:")).unwrap();
        u32::from_str_radix(line["Umask:".len()..].trim(), 8).unwrap()
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn new_files_follow_the_umask_and_replaced_files_keep_their_mode() {
        use std::os::unix::fs::PermissionsExt;
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o7777;
        let dir = tempfile::tempdir().unwrap();
        let new = dir.path().join("new.json");
        write_atomic(&new, b"x").unwrap();
        assert_eq!(mode(&new), 0o666 & !umask(), "umask {:o}", umask());
        let old = dir.path().join("old.json");
        std::fs::write(&old, "old").unwrap();
        for kept in [0o664, 0o600, 0o640] {
            std::fs::set_permissions(&old, std::fs::Permissions::from_mode(kept)).unwrap();
            write_atomic(&old, b"new").unwrap();
            assert_eq!(mode(&old), kept);
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_dangling_symlink_is_kept_and_its_target_created() {
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        let link = dir.path().join("link.json");
        // Relative to the link's directory, through a second link.
        std::os::unix::fs::symlink("sub/hop.json", &link).unwrap();
        std::os::unix::fs::symlink("target.json", sub.join("hop.json")).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(
            std::fs::read_to_string(sub.join("target.json")).unwrap(),
            "new"
        );
        let looped = dir.path().join("loop.json");
        std::os::unix::fs::symlink("loop.json", &looped).unwrap();
        assert!(write_atomic(&looped, b"x").is_err());
    }

    #[test]
    fn live_temporaries_are_registered_until_committed_or_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let a = AtomicFile::create(&dir.path().join("a")).unwrap();
        let b = AtomicFile::create(&dir.path().join("b")).unwrap();
        let here = || {
            live()
                .iter()
                .filter(|t| t.parent() == Some(dir.path()))
                .count()
        };
        assert_eq!(here(), 2);
        a.commit().unwrap();
        assert_eq!(here(), 1);
        drop(b);
        assert_eq!(here(), 0);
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
