//! Write-then-rename: a results directory (or file) is either complete or
//! absent, never half-written.
//!
//! [`AtomicDir`] builds a directory under a hidden sibling name and renames
//! it into place on [`AtomicDir::commit`]; dropped without a commit (an error
//! returned with `?`, a panic), it removes what it wrote. The sibling lies in
//! the same parent, so the rename never crosses a file system.

use std::ffi::{OsStr, OsString};
use std::fs::{self, File, OpenOptions};
use std::io::{ErrorKind, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::error::{Error, Result};

/// How many stamps to try before giving up on a unique sibling name.
const NAME_ATTEMPTS: u128 = 1000;

/// A directory written under a temporary name and renamed into place on
/// [`commit`](AtomicDir::commit).
#[derive(Debug)]
pub struct AtomicDir {
    /// The temporary directory being written, `.<name>.tmp-<pid>-<nanos>`.
    temp: PathBuf,
    /// Where it goes on commit.
    target: PathBuf,
    /// The parent of both.
    parent: PathBuf,
    /// The final component of `target`.
    name: OsString,
    /// Set once the rename has happened, so `Drop` leaves the result alone.
    committed: bool,
}

impl AtomicDir {
    /// Creates an empty temporary sibling of `final_dir` (creating the parent
    /// if needed). Nothing appears at `final_dir` until [`commit`](Self::commit).
    ///
    /// Fails if `final_dir` exists and is not a directory.
    pub fn create(final_dir: &Path) -> Result<AtomicDir> {
        let (parent, name) = parent_and_name(final_dir)?;
        refuse_non_directory(final_dir)?;
        fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
        let start = nanos();
        for attempt in 0..NAME_ATTEMPTS {
            let temp = sibling(&parent, &name, "tmp", start + attempt);
            match fs::create_dir(&temp) {
                Ok(()) => {
                    return Ok(AtomicDir {
                        temp,
                        target: final_dir.to_path_buf(),
                        parent,
                        name,
                        committed: false,
                    });
                }
                Err(e) if e.kind() == ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(Error::io(&temp, e)),
            }
        }
        Err(Error::Output {
            path: final_dir.to_path_buf(),
            reason: "could not find an unused temporary directory name beside it".into(),
        })
    }

    /// The temporary directory to write into.
    pub fn path(&self) -> &Path {
        &self.temp
    }

    /// Where the directory will be once committed.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Renames the directory into place and returns its final path.
    ///
    /// An existing directory at the target is first renamed aside to
    /// `.<name>.old-<pid>-<nanos>`, then the new one is renamed into place,
    /// then the old one is removed; if the second rename fails the old one is
    /// put back. At no instant does the target hold a partial directory.
    pub fn commit(self) -> Result<PathBuf> {
        self.commit_with(true)
    }

    /// [`AtomicDir::commit`] without syncing the folders: atomic, not durable
    /// (see [`crate::output::OutputOptions::durable`]).
    pub fn commit_atomic(self) -> Result<PathBuf> {
        self.commit_with(false)
    }

    fn commit_with(mut self, durable: bool) -> Result<PathBuf> {
        // Durability of the entries inside the directory (best effort: not
        // every platform can open a directory for syncing).
        if durable {
            sync_dir(&self.temp);
        }
        match fs::symlink_metadata(&self.target) {
            Err(e) if e.kind() == ErrorKind::NotFound => {
                fs::rename(&self.temp, &self.target).map_err(|e| Error::io(&self.target, e))?;
                self.committed = true;
            }
            Err(e) => return Err(Error::io(&self.target, e)),
            Ok(meta) if !meta.is_dir() => return Err(not_a_directory(&self.target)),
            Ok(_) => {
                let old = self.unused_sibling("old")?;
                fs::rename(&self.target, &old).map_err(|e| Error::io(&self.target, e))?;
                if let Err(e) = fs::rename(&self.temp, &self.target) {
                    // Put the previous results back; the error is the one to report.
                    let _ = fs::rename(&old, &self.target);
                    return Err(Error::io(&self.target, e));
                }
                self.committed = true;
                // The new results are in place: a failure to delete the old
                // ones leaves only a hidden sibling, not an error of this run.
                let _ = fs::remove_dir_all(&old);
            }
        }
        if durable {
            sync_dir(&self.parent);
        }
        Ok(self.target.clone())
    }

    /// A sibling name with `tag` that does not exist yet.
    fn unused_sibling(&self, tag: &str) -> Result<PathBuf> {
        let start = nanos();
        (0..NAME_ATTEMPTS)
            .map(|attempt| sibling(&self.parent, &self.name, tag, start + attempt))
            .find(|p| matches!(fs::symlink_metadata(p), Err(e) if e.kind() == ErrorKind::NotFound))
            .ok_or_else(|| Error::Output {
                path: self.target.clone(),
                reason: format!("could not find an unused `.{tag}` name beside it"),
            })
    }
}

impl Drop for AtomicDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.temp);
        }
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same
/// directory is written, synced and renamed over `path`, so a reader sees
/// either the old content or the new, never a prefix.
pub fn write_file_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let (parent, name) = parent_and_name(path)?;
    let start = nanos();
    let mut created = None;
    for attempt in 0..NAME_ATTEMPTS {
        let temp = sibling(&parent, &name, "tmp", start + attempt);
        match OpenOptions::new().write(true).create_new(true).open(&temp) {
            Ok(file) => {
                created = Some((temp, file));
                break;
            }
            Err(e) if e.kind() == ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(Error::io(&temp, e)),
        }
    }
    let Some((temp, mut file)) = created else {
        return Err(Error::Output {
            path: path.to_path_buf(),
            reason: "could not find an unused temporary file name beside it".into(),
        });
    };
    let written = file
        .write_all(bytes)
        .and_then(|()| file.sync_all())
        .and_then(|()| {
            drop(file);
            fs::rename(&temp, path)
        });
    if let Err(e) = written {
        let _ = fs::remove_file(&temp);
        return Err(Error::io(path, e));
    }
    sync_dir(&parent);
    Ok(())
}

/// The parent directory of `path` (`.` when it has none) and its final name.
fn parent_and_name(path: &Path) -> Result<(PathBuf, OsString)> {
    let name = path.file_name().ok_or_else(|| Error::Output {
        path: path.to_path_buf(),
        reason: "the path has no final name to create".into(),
    })?;
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Ok((parent, name.to_os_string()))
}

/// `parent/.<name>.<tag>-<pid>-<stamp>`.
fn sibling(parent: &Path, name: &OsStr, tag: &str, stamp: u128) -> PathBuf {
    let mut hidden = OsString::from(".");
    hidden.push(name);
    hidden.push(format!(".{tag}-{}-{stamp}", std::process::id()));
    parent.join(hidden)
}

/// Nanoseconds since the Unix epoch (0 if the clock is before it).
fn nanos() -> u128 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0)
}

fn not_a_directory(path: &Path) -> Error {
    Error::Output {
        path: path.to_path_buf(),
        reason: "it exists and is not a directory".into(),
    }
}

/// Fails early if `path` exists as something other than a directory.
fn refuse_non_directory(path: &Path) -> Result<()> {
    match fs::symlink_metadata(path) {
        Ok(meta) if !meta.is_dir() => Err(not_a_directory(path)),
        _ => Ok(()),
    }
}

/// Syncs a directory's entries to disk where the platform allows it.
fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Names in `dir`, sorted.
    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn drop_without_commit_leaves_nothing() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        {
            let dir = AtomicDir::create(&target).unwrap();
            assert!(dir.path().is_dir());
            let name = dir
                .path()
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned();
            assert!(name.starts_with(".out.tmp-"), "{name}");
            fs::write(dir.path().join("a.txt"), b"partial").unwrap();
            assert!(!target.exists());
        }
        assert!(!target.exists());
        assert!(
            entries(root.path()).is_empty(),
            "{:?}",
            entries(root.path())
        );
    }

    #[test]
    fn commit_creates_parent_and_target() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("deep/er/out");
        let dir = AtomicDir::create(&target).unwrap();
        fs::write(dir.path().join("a.txt"), b"new").unwrap();
        assert_eq!(dir.commit().unwrap(), target);
        assert_eq!(fs::read(target.join("a.txt")).unwrap(), b"new");
        assert_eq!(entries(&root.path().join("deep/er")), ["out"]);
    }

    #[test]
    fn commit_replaces_an_existing_directory() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        fs::create_dir(&target).unwrap();
        fs::write(target.join("old.txt"), b"old").unwrap();
        let dir = AtomicDir::create(&target).unwrap();
        fs::write(dir.path().join("new.txt"), b"new").unwrap();
        // The old results stay readable until the commit.
        assert!(target.join("old.txt").exists());
        dir.commit().unwrap();
        assert_eq!(entries(&target), ["new.txt"]);
        assert_eq!(
            entries(root.path()),
            ["out"],
            "no .old or .tmp sibling left"
        );
    }

    #[test]
    fn error_and_panic_paths_leave_no_directory() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        let failing = || -> Result<PathBuf> {
            let dir = AtomicDir::create(&target)?;
            fs::write(dir.path().join("a.txt"), b"partial")
                .map_err(|e| Error::io(dir.path(), e))?;
            Err(Error::Usage("simulated failure".into()))?;
            dir.commit()
        };
        assert!(failing().is_err());
        let panicking = std::panic::catch_unwind(|| {
            let dir = AtomicDir::create(&target).unwrap();
            fs::write(dir.path().join("a.txt"), b"partial").unwrap();
            panic!("simulated panic while writing");
        });
        assert!(panicking.is_err());
        assert!(!target.exists());
        assert!(
            entries(root.path()).is_empty(),
            "{:?}",
            entries(root.path())
        );
    }

    #[test]
    fn refuses_a_file_in_the_way() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        fs::write(&target, b"user data").unwrap();
        assert!(matches!(
            AtomicDir::create(&target),
            Err(Error::Output { .. })
        ));
        assert_eq!(fs::read(&target).unwrap(), b"user data");
        let parent_is_file = target.join("results");
        assert!(AtomicDir::create(&parent_is_file).is_err());
        assert_eq!(entries(root.path()), ["out"]);
    }

    #[test]
    fn write_file_atomic_replaces_content() {
        let root = tempfile::tempdir().unwrap();
        let path = root.path().join("f.json");
        write_file_atomic(&path, b"one").unwrap();
        write_file_atomic(&path, b"two").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"two");
        assert_eq!(entries(root.path()), ["f.json"]);
        assert!(write_file_atomic(&root.path().join("missing/f.json"), b"x").is_err());
        assert_eq!(entries(root.path()), ["f.json"]);
    }
}
