//! Putting one recording's results in place: complete, or not at all.
//!
//! The results are written by [`write_results`] into an empty hidden
//! staging folder `.<name>.tmp-<pid>-<ns>` (itself built and renamed into
//! place atomically), `identity.json` is added, and only then is the staging
//! folder renamed to `<name>`. A crash, `kill -9` or full disk at any point
//! leaves at most hidden `.<name>.tmp-…`/`.<name>.old-…` folders, which the
//! walks ignore and the next attempt at the same recording removes.

use std::fs;
use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};
use crate::output::{AtomicDir, OutputOptions, write_results};
use crate::process::Results;

use super::identity::{FILE as IDENTITY, Identity};

/// Writes `results` and `identity` as the results folder `dir`, replacing
/// earlier results there (a folder holding `summary.json`, or empty); a
/// foreign folder in the way is refused.
pub fn write(
    dir: &Path,
    results: &Results,
    identity: &Identity,
    opts: &OutputOptions,
) -> Result<()> {
    remove_stale(dir);
    check_replaceable(dir)?;
    let stage = AtomicDir::create(dir)?;
    // Always durable: resume trusts the results it finds after a crash.
    let durable = OutputOptions {
        durable: true,
        ..*opts
    };
    write_results(results, stage.path(), &durable)?;
    let path = stage.path().join(IDENTITY);
    let written = fs::File::create(&path).and_then(|mut f| {
        f.write_all(&identity.to_json())?;
        f.sync_all()
    });
    written.map_err(|e| Error::io(dir.join(IDENTITY), e))?;
    stage.commit()?;
    Ok(())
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
