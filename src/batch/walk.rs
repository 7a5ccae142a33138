//! Finding the recordings of an archive and the results under an output folder.
//!
//! Both walks visit folders in byte order of their names, skip hidden
//! entries (names starting with `.`: version-control folders, and the
//! temporary folders of interrupted writes), follow symbolic links to
//! folders but visit each real folder once (so a link loop ends), and
//! report unreadable folders instead of stopping.

use std::collections::HashSet;
use std::ffi::OsString;
use std::fs;
use std::path::{Component, Path, PathBuf};

use crate::error::{Error, Result};

/// The file that makes a folder a recording.
pub const MANIFEST: &str = "manifest.toml";

/// A folder found by a walk, relative to the walk's root.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Found {
    /// The folder's path components below the root (empty: the root itself).
    pub components: Vec<OsString>,
}

impl Found {
    /// The relative path with `/` separators (`.` for the root); names that
    /// are not UTF-8 are converted lossily.
    pub fn relative(&self) -> String {
        if self.components.is_empty() {
            return ".".into();
        }
        self.components
            .iter()
            .map(|c| c.to_string_lossy())
            .collect::<Vec<_>>()
            .join("/")
    }

    /// The folder under `root`.
    pub fn under(&self, root: &Path) -> PathBuf {
        let mut p = root.to_path_buf();
        p.extend(&self.components);
        p
    }
}

/// What a walk found.
#[derive(Debug, Default)]
pub struct Walk {
    /// Matching folders, sorted by their components.
    pub found: Vec<Found>,
    /// Folders that could not be read, with the error.
    pub unreadable: Vec<(Found, Error)>,
}

/// Every folder under `root` (the root included) that holds a file named
/// `marker`. With `descend_into_matches` false a matching folder's
/// subfolders are not searched (results folders are leaves).
pub fn walk(root: &Path, marker: &str, descend_into_matches: bool, skip: Option<&Path>) -> Walk {
    let mut out = Walk::default();
    let mut seen = HashSet::new();
    let mut stack = vec![Found {
        components: Vec::new(),
    }];
    while let Some(here) = stack.pop() {
        let dir = here.under(root);
        if let Ok(real) = fs::canonicalize(&dir)
            && (Some(real.as_path()) == skip || !seen.insert(real))
        {
            continue;
        }
        let entries = match read_sorted(&dir) {
            Ok(entries) => entries,
            Err(e) => {
                out.unreadable.push((here, e));
                continue;
            }
        };
        let matched = entries
            .iter()
            .any(|(name, is_dir)| !is_dir && name.as_os_str() == marker);
        if matched {
            out.found.push(here.clone());
            if !descend_into_matches {
                continue;
            }
        }
        // Reverse, so that the stack pops folders in name order.
        for (name, is_dir) in entries.into_iter().rev() {
            if is_dir && !is_hidden(&name) {
                let mut components = here.components.clone();
                components.push(name);
                stack.push(Found { components });
            }
        }
    }
    out.found.sort();
    out.unreadable.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// Entries of `dir` (name, is a folder after following links), sorted by name.
fn read_sorted(dir: &Path) -> Result<Vec<(OsString, bool)>> {
    let mut entries = Vec::new();
    for entry in fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let path = entry.path();
        // A dangling link or a vanished entry is neither a folder nor a
        // manifest; `metadata` follows links.
        let is_dir = fs::metadata(&path).map(|m| m.is_dir()).unwrap_or(false);
        entries.push((entry.file_name(), is_dir));
    }
    entries.sort();
    Ok(entries)
}

/// Whether a name is hidden (starts with `.`).
pub fn is_hidden(name: &std::ffi::OsStr) -> bool {
    name.as_encoded_bytes().first() == Some(&b'.')
}

/// `path` made absolute with symbolic links resolved as far as it exists,
/// and `.`/`..` removed from the part that does not exist yet.
pub fn resolve(path: &Path) -> Result<PathBuf> {
    let absolute = std::path::absolute(path).map_err(|e| Error::io(path, e))?;
    let mut existing = absolute.as_path();
    let mut missing = Vec::new();
    loop {
        if let Ok(real) = fs::canonicalize(existing) {
            let mut p = real;
            for c in missing.into_iter().rev() {
                match c {
                    Component::ParentDir => {
                        p.pop();
                    }
                    Component::CurDir => {}
                    other => p.push(other.as_os_str()),
                }
            }
            return Ok(p);
        }
        match (existing.parent(), existing.components().next_back()) {
            (Some(parent), Some(last)) => {
                missing.push(last);
                existing = parent;
            }
            _ => return Ok(absolute),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(p: &Path) {
        fs::create_dir_all(p.parent().unwrap()).unwrap();
        fs::write(p, b"").unwrap();
    }

    #[test]
    fn finds_sorted_skips_hidden_and_survives_loops() {
        let root = tempfile::tempdir().unwrap();
        let r = root.path();
        for p in [
            "b/manifest.toml",
            "a/x/manifest.toml",
            "a/manifest.toml",
            ".git/manifest.toml",
            "c/.hidden/manifest.toml",
            "a-b/manifest.toml",
        ] {
            touch(&r.join(p));
        }
        fs::create_dir_all(r.join("empty/deeper")).unwrap();
        #[cfg(unix)]
        std::os::unix::fs::symlink(r, r.join("b/loop")).unwrap();
        let w = walk(r, MANIFEST, true, None);
        let rel: Vec<String> = w.found.iter().map(Found::relative).collect();
        assert_eq!(rel, ["a", "a/x", "a-b", "b"]);
        assert!(w.unreadable.is_empty());
        let leaves = walk(r, MANIFEST, false, None);
        let rel: Vec<String> = leaves.found.iter().map(Found::relative).collect();
        assert_eq!(rel, ["a", "a-b", "b"]);
        let skipped = walk(
            r,
            MANIFEST,
            true,
            Some(&fs::canonicalize(r.join("a")).unwrap()),
        );
        let rel: Vec<String> = skipped.found.iter().map(Found::relative).collect();
        assert_eq!(rel, ["a-b", "b"]);
    }

    #[test]
    fn resolve_handles_missing_tails() {
        let root = tempfile::tempdir().unwrap();
        let real = fs::canonicalize(root.path()).unwrap();
        assert_eq!(
            resolve(&root.path().join("new/./x/../y")).unwrap(),
            real.join("new/y")
        );
        assert_eq!(resolve(root.path()).unwrap(), real);
    }
}
