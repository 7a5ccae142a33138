//! `--shard I/N`: a deterministic share of an archive, with no coordinator.
//!
//! A recording belongs to shard `mix(fnv1a64(path)) mod N`, where `path` is
//! its folder relative to the archive with `/` separators (UTF-8, lossily
//! converted where a name is not) and `mix` is SplitMix64's finaliser. The
//! share depends only on that path: not on the order directories list their
//! entries, not on which other recordings exist, not on the machine. So
//! shards `0..N` partition the archive exactly, and a recording added later
//! joins one shard without moving any other.

use std::fmt;
use std::str::FromStr;

use crate::process::Fnv64;

/// Shard `index` of `count` (`0 <= index < count`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Shard {
    /// This shard, from 0.
    pub index: u64,
    /// How many shards the archive is split into.
    pub count: u64,
}

impl Shard {
    /// The whole archive (`0/1`).
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Shard `index` of `count`, or why not.
    pub fn new(index: u64, count: u64) -> Result<Shard, String> {
        if count == 0 {
            return Err("the shard count N in I/N must be at least 1".into());
        }
        if index >= count {
            return Err(format!(
                "shard index {index} is not below the count {count}: shards are numbered 0..N-1 (Slurm: --array=0-{})",
                count - 1
            ));
        }
        Ok(Shard { index, count })
    }

    /// Whether this is the whole archive.
    pub fn is_all(&self) -> bool {
        self.count == 1
    }

    /// Whether the recording at `relative` (`/`-separated) is in this shard.
    pub fn contains(&self, relative: &str) -> bool {
        shard_of(relative, self.count) == self.index
    }
}

/// The shard (of `count`) that the recording at `relative` belongs to.
pub fn shard_of(relative: &str, count: u64) -> u64 {
    let mut h = Fnv64::new();
    h.write(relative.as_bytes());
    mix(h.0) % count.max(1)
}

/// SplitMix64's finaliser: spreads FNV's weak high bits over the whole word.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl FromStr for Shard {
    type Err = String;

    /// Parses `I/N`, e.g. `3/16`.
    fn from_str(s: &str) -> Result<Shard, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}` is not I/N (e.g. 0/4: the first of four shards)"))?;
        let parse = |t: &str, what: &str| {
            t.trim()
                .parse::<u64>()
                .map_err(|_| format!("`{s}`: {what} `{t}` is not a non-negative integer"))
        };
        Shard::new(parse(i, "the index")?, parse(n, "the count")?)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_refuses() {
        assert_eq!(
            "3/16".parse::<Shard>().unwrap(),
            Shard {
                index: 3,
                count: 16
            }
        );
        assert_eq!("0/1".parse::<Shard>().unwrap(), Shard::ALL);
        for bad in ["", "3", "16/16", "1/0", "-1/4", "a/4", "1/b", "1/2/3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn shards_partition_and_are_fixed() {
        let paths: Vec<String> = (0..500)
            .map(|i| format!("site{}/run{i:03}", i % 7))
            .collect();
        let n = 16;
        let mut sizes = vec![0usize; n as usize];
        for p in &paths {
            let owners: Vec<u64> = (0..n)
                .filter(|&i| Shard::new(i, n).unwrap().contains(p))
                .collect();
            assert_eq!(owners.len(), 1, "{p}: {owners:?}");
            sizes[owners[0] as usize] += 1;
        }
        // Roughly balanced: 500/16 ≈ 31 each; a binomial's 5σ band is ±27.
        assert!(sizes.iter().all(|&s| (4..=58).contains(&s)), "{sizes:?}");
        // The assignment is a pure function of the path, pinned here: a
        // change would move results between shards of existing clusters.
        // (Computed independently: FNV-1a 64, SplitMix64 finaliser, mod N.)
        assert_eq!(shard_of("site0/run000", 16), 9);
        assert_eq!(shard_of("2024/site-a/run1", 16), 7);
        assert_eq!(shard_of("2024/site-a/run1", 3), 1);
        assert_eq!(shard_of("loose", 16), 15);
        assert_eq!(shard_of("", 1), 0);
    }
}
