//! An output path checked before any work: its directory exists, it is not
//! a directory, and it is none of the command's inputs (the same file by
//! canonical path, or by inode as hard links are), so that no input is
//! replaced by an output and no run is lost to a path that cannot be written.

use std::path::{Path, PathBuf};

use anyhow::anyhow;

/// Checks output `path`, given as option `opt`, against the `inputs`, each
/// named by what it is (`input scenario`, `input`); returns what the path
/// will be once written.
pub(crate) fn check_output(
    opt: &str,
    path: &Path,
    inputs: &[(&str, &Path)],
) -> anyhow::Result<PathBuf> {
    let dir = parent(path);
    if !dir.is_dir() {
        return Err(anyhow!(
            "{opt} {}: directory {} does not exist",
            path.display(),
            dir.display()
        ));
    }
    if path.is_dir() {
        return Err(anyhow!("{opt} {}: is a directory", path.display()));
    }
    let Some(id) = identity(path) else {
        return Err(anyhow!("{opt} {}: not a file name", path.display()));
    };
    if let Some((what, input)) = inputs.iter().find(|(_, i)| same_file(path, &id, i)) {
        return Err(anyhow!(
            "{opt} {}: is the {what} {}",
            path.display(),
            input.display()
        ));
    }
    Ok(id)
}

/// What a path will be once written: its canonical form, or its canonical
/// directory and name when it does not exist yet.
fn identity(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = std::fs::canonicalize(path) {
        return Some(p);
    }
    let dir = parent(path);
    Some(std::fs::canonicalize(dir).ok()?.join(path.file_name()?))
}

/// Whether `a` (whose identity is `id_a`) and `b` name the same file: the
/// same canonical path, or (both existing) the same inode.
pub(crate) fn same_file(a: &Path, id_a: &Path, b: &Path) -> bool {
    if identity(b).as_deref() == Some(id_a) {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.is_file() && x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    false
}

/// The directory a path is written in (`.` for a bare name).
pub(crate) fn parent(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}
