//! Putting recordings' results in place: complete, or not at all.
//!
//! The results are written by [`write_results`] into an empty hidden
//! staging folder `.<name>.tmp-<pid>-<ns>` (itself built and renamed into
//! place atomically), `identity.json` is added ([`prepare`]), and only then
//! is the staging folder renamed to `<name>` ([`commit`]). A crash, `kill -9`
//! or full disk at any point leaves at most hidden `.<name>.tmp-…`/
//! `.<name>.old-…` folders, which the walks ignore and the next attempt at
//! the same recording removes.
//!
//! # Durability, in groups
//! Resume trusts what it finds after a crash or power cut: a results folder
//! whose `identity.json` matches is skipped, so it must be complete on disk,
//! not only in the page cache. [`commit`] puts a group of staged folders in
//! place with three steps, each finished before the next starts:
//!
//! 1. the content of every staged folder is made durable: on Linux one
//!    `syncfs` of the output file system for the whole group ([`Syncer`]),
//!    elsewhere (or for a folder on another file system, or when `syncfs`
//!    reports an error) every file is synced (`fsync`), then every staging
//!    folder (its entries);
//! 2. each staging folder is renamed to its final name;
//! 3. each distinct parent folder is synced once (the renames).
//!
//! A rename is issued only after its folder's content is durable (step 1
//! returned), so whichever renames a power cut keeps, each one names a
//! complete folder; one it loses leaves a hidden staging folder, and that
//! recording is redone. A recording is reported done only after step 3.
//! Grouping changes when results appear, not what they are: batch commits a
//! group once it holds about [`GROUP_WORK_S`] of processing or
//! [`GROUP_RECORDINGS`] recordings (and at the end), so a crash costs at
//! most that much work, and many small recordings share one file-system
//! sync instead of paying ~10 `fsync`s each (each one a journal commit: on a
//! busy ext4 disk 2–4 ms apiece, most of a small recording's time). A
//! recording that alone takes longer than [`GROUP_WORK_S`] is committed on
//! its own, as soon as it is staged.
//!
//! `syncfs` writes back the whole file system, other programs' data
//! included; it reports a write-back error of any file on it since the
//! previous call on the same descriptor (Linux ≥ 5.8; [`Syncer`] opens its
//! descriptor before any results are written, so no error of ours falls
//! before it). On an error the group falls back to syncing file by file,
//! which names the file that failed.

use std::collections::BTreeSet;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::output::{AtomicDir, OutputOptions, write_results};
use crate::process::Results;

use super::identity::{FILE as IDENTITY, Identity};

/// Processing time (s) of the staged recordings at which their group is
/// committed: the most work a crash can cost, per batch.
pub const GROUP_WORK_S: f64 = 0.5;

/// Staged recordings at which their group is committed whatever their time.
pub const GROUP_RECORDINGS: usize = 64;

/// One recording's results, written in full into their hidden staging
/// folder and not yet in place.
#[derive(Debug)]
pub struct Staged {
    stage: AtomicDir,
    /// Every file written in the staging folder.
    files: Vec<PathBuf>,
    /// The staging folder's file system (`st_dev`; None where unknown).
    device: Option<u64>,
}

/// Makes staged content durable (step 1 of [`commit`]).
#[derive(Debug)]
pub struct Syncer {
    /// The output folder, opened before any results were written, and its
    /// file system: the target of `syncfs`.
    fs: Option<(fs::File, u64)>,
}

impl Syncer {
    /// A syncer for results under `out` (an existing folder): `syncfs` of
    /// its file system where the platform has it, else file by file.
    pub fn new(out: &Path) -> Syncer {
        let fs = if cfg!(target_os = "linux") {
            fs::File::open(out)
                .ok()
                .and_then(|f| Some((device(&f.metadata().ok()?)?, f)))
                .map(|(dev, f)| (f, dev))
        } else {
            None
        };
        Syncer { fs }
    }

    /// A syncer that syncs file by file.
    pub fn file_by_file() -> Syncer {
        Syncer { fs: None }
    }

    /// Step 1 for `staged`, in order: each folder's content durable, or the
    /// error that stopped it.
    fn sync(&self, staged: Vec<Staged>) -> Vec<Result<Staged>> {
        let whole_fs = self.fs.as_ref().is_some_and(|(file, dev)| {
            staged.iter().any(|s| s.device == Some(*dev)) && syncfs(file)
        });
        let dev = self.fs.as_ref().map(|(_, dev)| *dev);
        staged
            .into_iter()
            .map(|s| {
                if !(whole_fs && s.device == dev) {
                    s.sync_files()?;
                }
                Ok(s)
            })
            .collect()
    }
}

/// `st_dev` of a file's metadata (None off Unix).
fn device(meta: &fs::Metadata) -> Option<u64> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        Some(meta.dev())
    }
    #[cfg(not(unix))]
    {
        let _ = meta;
        None
    }
}

/// `syncfs(2)` of the file system holding `file`: whether it succeeded
/// (false off Linux).
fn syncfs(file: &fs::File) -> bool {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        // SAFETY: the descriptor belongs to `file`, which is borrowed for
        // the whole call, so it is open; syncfs only reads it.
        unsafe { libc::syncfs(file.as_raw_fd()) == 0 }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = file;
        false
    }
}

impl Staged {
    /// The results folder it becomes.
    pub fn target(&self) -> &Path {
        self.stage.target()
    }

    /// Step 1 of [`commit`] for this folder, file by file: its files, then
    /// its entries.
    fn sync_files(&self) -> Result<()> {
        for file in &self.files {
            let synced = fs::File::open(file).and_then(|f| f.sync_all());
            // (named by its final path: the staging name means nothing to a user)
            let shown = self.target().join(file.file_name().unwrap_or_default());
            synced.map_err(|e| Error::io(shown, e))?;
        }
        sync_dir(self.stage.path());
        Ok(())
    }
}

/// Writes `results` and `identity` into a new staging folder for the
/// results folder `dir`, which [`commit`] puts in place. Earlier results
/// at `dir` (a folder holding `summary.json`, or empty) stay there until
/// then; a foreign folder in the way is refused.
pub fn prepare(
    dir: &Path,
    results: &Results,
    identity: &Identity,
    opts: &OutputOptions,
) -> Result<Staged> {
    remove_stale(dir);
    check_replaceable(dir)?;
    let stage = AtomicDir::create(dir)?;
    // Not synced file by file: `commit` syncs the whole group at once.
    let atomic = OutputOptions {
        durable: false,
        ..*opts
    };
    let mut files = write_results(results, stage.path(), &atomic)?.files;
    let path = stage.path().join(IDENTITY);
    fs::File::create(&path)
        .and_then(|mut f| f.write_all(&identity.to_json()))
        .map_err(|e| Error::io(dir.join(IDENTITY), e))?;
    files.push(path);
    let device = fs::metadata(stage.path()).ok().as_ref().and_then(device);
    Ok(Staged {
        stage,
        files,
        device,
    })
}

/// Puts staged results in place, durably (module docs: sync, rename, sync
/// the parents). One result per staged folder, in order; a folder that
/// fails is removed and the others go on.
pub fn commit(syncer: &Syncer, staged: Vec<Staged>) -> Vec<Result<()>> {
    let synced = syncer.sync(staged);
    let mut parents = BTreeSet::new();
    let outcomes = synced
        .into_iter()
        .map(|s| {
            let target = s?.stage.commit_atomic()?;
            if let Some(parent) = target.parent() {
                parents.insert(parent.to_path_buf());
            }
            Ok(())
        })
        .collect();
    for parent in &parents {
        sync_dir(parent);
    }
    outcomes
}

/// Writes `results` and `identity` as the results folder `dir`, durably:
/// [`prepare`] and [`commit`] of that one folder.
pub fn write(
    dir: &Path,
    results: &Results,
    identity: &Identity,
    opts: &OutputOptions,
) -> Result<()> {
    let staged = prepare(dir, results, identity, opts)?;
    commit(&Syncer::file_by_file(), vec![staged])
        .pop()
        .expect("one outcome per staged folder")
}

/// Syncs a folder's entries where the platform allows it (best effort, as
/// [`AtomicDir::commit`]: not every platform can open a folder to sync it).
fn sync_dir(dir: &Path) {
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Replaces the `identity.json` of the complete results in `dir` (a
/// `--rehash` run that found the content unchanged under new times).
pub fn refresh_identity(dir: &Path, identity: &Identity) -> Result<()> {
    crate::output::write_file_atomic(&dir.join(IDENTITY), &identity.to_json())
}

/// Refuses a folder that exists, is not empty and holds no `summary.json`.
fn check_replaceable(dir: &Path) -> Result<()> {
    let Ok(mut entries) = fs::read_dir(dir) else {
        return Ok(()); // absent (or not a folder: AtomicDir says so)
    };
    if entries.next().is_none() || dir.join("summary.json").is_file() {
        return Ok(());
    }
    Err(Error::Output {
        path: dir.to_path_buf(),
        reason: "the folder exists and holds no summary.json, so it is not earlier spinoff results; refusing to replace it".into(),
    })
}

/// Removes the hidden leftovers of interrupted writes of `dir`:
/// `.<name>.tmp-<pid>-<ns>`, `.<name>.old-<pid>-<ns>` and the staging
/// folder's own `..<name>.tmp-<pid>-<ns>.{tmp,old}-<pid>-<ns>`.
///
/// Only this recording's names are touched, and a recording belongs to one
/// shard, so concurrent shards writing into one output folder never remove
/// each other's work.
fn remove_stale(dir: &Path) {
    let (Some(parent), Some(name)) = (dir.parent(), dir.file_name()) else {
        return;
    };
    let Ok(entries) = fs::read_dir(parent) else {
        return;
    };
    let name = name.to_string_lossy();
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        if is_leftover(&name, &file_name.to_string_lossy()) {
            let path = entry.path();
            let _ = match fs::symlink_metadata(&path) {
                Ok(m) if m.is_dir() => fs::remove_dir_all(&path),
                Ok(_) => fs::remove_file(&path),
                Err(_) => Ok(()),
            };
        }
    }
}

/// Whether `entry` is a leftover of an interrupted write of `name`.
fn is_leftover(name: &str, entry: &str) -> bool {
    // `<tag>-<digits>-<digits>` with tag tmp or old, then the rest.
    fn digits(s: &str) -> Option<&str> {
        let n = s.bytes().take_while(u8::is_ascii_digit).count();
        (n > 0).then(|| &s[n..])
    }
    fn stamp(s: &str) -> Option<&str> {
        let s = s.strip_prefix("tmp-").or_else(|| s.strip_prefix("old-"))?;
        digits(digits(s)?.strip_prefix('-')?)
    }
    if let Some(rest) = entry.strip_prefix('.').and_then(|e| e.strip_prefix(name)) {
        let rest = rest.strip_prefix('.').and_then(stamp);
        if rest == Some("") {
            return true;
        }
    }
    // The staging folder's own temporaries: `.` + `.<name>.tmp-p-n` + `.tmp-p-n`.
    if let Some(rest) = entry.strip_prefix("..").and_then(|e| e.strip_prefix(name)) {
        let inner = rest.strip_prefix(".tmp-").map(|r| format!("tmp-{r}"));
        if let Some(inner) = inner {
            let rest = stamp(&inner)
                .and_then(|r| r.strip_prefix('.'))
                .and_then(stamp);
            return rest == Some("");
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::{BackendKind, Engine};
    use crate::batch::identity::{Inputs, ResultOptions};
    use crate::progress::Progress;
    use crate::recording::Recording;
    use crate::sim::{SimConfig, simulate};

    /// A tiny recording's results and identity (reference backend).
    fn tiny(root: &Path) -> (Results, Identity) {
        let toml = r#"
sensor = "nav-fog"
duration_s = 8.0
physics = "patent-eq1"
[tilt]
x_urad = 40.0
[[gyro]]
name = "fwd"
rotation_hz = 1.0
[[gyro]]
name = "rev"
rotation_hz = -1.0
[[pair]]
forward = "fwd"
reverse = "rev"
"#;
        let cfg = SimConfig::parse(Path::new("t.toml"), toml).unwrap();
        let rec = root.join("rec");
        simulate(&cfg).unwrap().write(&rec).unwrap();
        let manifest = rec.join("manifest.toml");
        let (engine, why) = Engine::select(BackendKind::Reference).unwrap();
        let recording = Recording::open(&manifest).unwrap();
        let results =
            crate::process::process(&recording, &engine, &why, &Progress::hidden()).unwrap();
        let options = ResultOptions::new(&engine, &OutputOptions::default());
        let identity = Inputs::read(&manifest, &options).unwrap().identity;
        (results, identity)
    }

    /// Names in `dir`, sorted.
    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_group_commits_whole_folders_and_one_failure_spares_the_rest() {
        let root = tempfile::tempdir().unwrap();
        let (results, identity) = tiny(root.path());
        let opts = OutputOptions::default();
        let single = root.path().join("single");
        write(&single, &results, &identity, &opts).unwrap();
        let expected = names(&single);
        assert!(expected.contains(&IDENTITY.to_string()), "{expected:?}");
        for (k, syncer) in [(0, Syncer::new(root.path())), (1, Syncer::file_by_file())] {
            #[cfg(target_os = "linux")]
            assert_eq!(syncer.fs.is_some(), k == 0, "syncfs is used on Linux");
            let out = root.path().join(format!("out{k}"));
            fs::create_dir_all(&out).unwrap();
            let staged: Vec<Staged> = ["a", "b", "c"]
                .iter()
                .map(|n| prepare(&out.join(n), &results, &identity, &opts).unwrap())
                .collect();
            // Nothing is visible before the commit.
            assert!(
                names(&out).iter().all(|n| n.starts_with('.')),
                "{:?}",
                names(&out)
            );
            // A file appears where b's results go: b fails, a and c do not.
            fs::write(out.join("b"), b"user data").unwrap();
            let outcomes = commit(&syncer, staged);
            assert!(outcomes[0].is_ok() && outcomes[2].is_ok(), "{outcomes:?}");
            let err = outcomes[1].as_ref().unwrap_err().to_string();
            assert!(
                err.contains("b") && err.contains("not a directory"),
                "{err}"
            );
            assert_eq!(fs::read(out.join("b")).unwrap(), b"user data");
            assert_eq!(names(&out), ["a", "b", "c"], "no hidden leftovers");
            for n in ["a", "c"] {
                assert_eq!(names(&out.join(n)), expected);
                for f in &expected {
                    assert_eq!(
                        fs::read(out.join(n).join(f)).unwrap(),
                        fs::read(single.join(f)).unwrap(),
                        "{n}/{f}"
                    );
                }
                assert_eq!(Identity::load(&out.join(n)).as_ref(), Some(&identity));
            }
        }
    }

    #[test]
    fn a_crash_before_the_commit_leaves_only_what_the_next_attempt_removes() {
        let root = tempfile::tempdir().unwrap();
        let (results, identity) = tiny(root.path());
        let opts = OutputOptions::default();
        let out = root.path().join("out");
        let dir = out.join("a");
        // A crash after staging, before the commit: the process ends
        // without the staging folder's cleanup.
        std::mem::forget(prepare(&dir, &results, &identity, &opts).unwrap());
        let left = names(&out);
        assert!(!dir.exists());
        assert!(
            !left.is_empty() && left.iter().all(|n| is_leftover("a", n)),
            "{left:?}"
        );
        assert_eq!(Identity::load(&dir), None, "resume redoes it");
        // The next attempt removes the leftovers and puts its results in place.
        let staged = prepare(&dir, &results, &identity, &opts).unwrap();
        let outcome = commit(&Syncer::new(&out), vec![staged]).pop().unwrap();
        assert!(outcome.is_ok(), "{outcome:?}");
        assert_eq!(names(&out), ["a"]);
        assert_eq!(Identity::load(&dir).as_ref(), Some(&identity));
    }

    #[test]
    fn leftovers_are_recognised_exactly() {
        for yes in [
            ".run1.tmp-12-345",
            ".run1.old-1-2",
            "..run1.tmp-12-345.tmp-12-346",
            "..run1.tmp-1-2.old-3-4",
        ] {
            assert!(is_leftover("run1", yes), "{yes}");
        }
        for no in [
            "run1",
            ".run1",
            ".run1.tmp-",
            ".run1.tmp-12",
            ".run1.tmp-12-",
            ".run1.tmp-1-2x",
            ".run1.b.tmp-1-2",
            ".run10.tmp-1-2",
            "..run1.old-1-2.tmp-3-4",
            ".run1.tmp-1-2.tmp-3-4",
        ] {
            assert!(!is_leftover("run1", no), "{no}");
        }
        // A sibling recording whose name extends this one's is not touched.
        assert!(!is_leftover("run1", ".run1.tmp-1-2.tmp-3-4"));
        assert!(is_leftover("run1.tmp-1-2", ".run1.tmp-1-2.tmp-3-4"));
    }

    #[test]
    fn stale_leftovers_are_removed_and_foreign_folders_refused() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("run1");
        fs::create_dir_all(root.path().join(".run1.tmp-1-2/x")).unwrap();
        fs::create_dir_all(root.path().join("..run1.tmp-1-2.tmp-1-3")).unwrap();
        fs::create_dir_all(root.path().join(".run10.tmp-1-2")).unwrap();
        remove_stale(&dir);
        let mut left: Vec<String> = fs::read_dir(root.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, [".run10.tmp-1-2"]);

        fs::create_dir_all(&dir).unwrap();
        assert!(check_replaceable(&dir).is_ok());
        fs::write(dir.join("notes.txt"), b"mine").unwrap();
        assert!(check_replaceable(&dir).is_err());
        fs::write(dir.join("summary.json"), b"{}").unwrap();
        assert!(check_replaceable(&dir).is_ok());
    }
}
