//! `--shard I/N`: a deterministic share of an archive, with no coordinator.
//!
//! A recording belongs to shard `mix(fnv1a64(path)) mod N`, where `path` is
//! its folder relative to the archive with `/` separators (UTF-8, lossily
//! converted where a name is not) and `mix` is SplitMix64's finaliser. The
//! share depends only on that path: not on the order directories list their
//! entries, not on which other recordings exist, not on the machine. So
//! shards `0..N` partition the archive exactly, and a recording added later
//! joins one shard without moving any other.
//!
//! In a Slurm job array, `--shard slurm` ([`Shard::from_slurm`]) reads the
//! task's index and the array's size from Slurm's environment, so one job
//! script serves an array of any size.

use std::fmt;
use std::str::FromStr;

use crate::identity::Fnv64;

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

    /// The shard of a Slurm job array task (`--shard slurm`): index
    /// `SLURM_ARRAY_TASK_ID`, count `SLURM_ARRAY_TASK_MAX + 1` (the array
    /// must be `0..N-1`: `SLURM_ARRAY_TASK_MIN` 0 and, where
    /// `SLURM_ARRAY_TASK_COUNT` is set, no gaps), or `SLURM_ARRAY_TASK_COUNT`
    /// where MIN/MAX are not set. `var` looks a variable up (e.g.
    /// `|k| std::env::var(k).ok()`). Refuses, naming the variable, outside an
    /// array task, on a value that is not a number, and on an array that does
    /// not number its tasks `0..N-1` (a step, a list with gaps, or one task
    /// re-submitted alone as `--array=I`, whose array would be `I..I`): any of
    /// those would silently take the wrong share.
    pub fn from_slurm(var: impl Fn(&str) -> Option<String>) -> Result<Shard, String> {
        let get =
            |k: &str| -> Result<Option<u64>, String> {
                match var(k) {
                    None => Ok(None),
                    Some(v) => v.trim().parse::<u64>().map(Some).map_err(|_| {
                        format!("--shard slurm: {k}=`{v}` is not a non-negative integer")
                    }),
                }
            };
        let Some(id) = get("SLURM_ARRAY_TASK_ID")? else {
            let job = match var("SLURM_JOB_ID") {
                Some(j) => format!(" (Slurm job {j} is not an array job)"),
                None => String::new(),
            };
            return Err(format!(
                "--shard slurm: SLURM_ARRAY_TASK_ID is not set: this is not a task of a Slurm job array{job}; \
                 submit with `sbatch --array=0-N-1` (N shards) or give --shard I/N"
            ));
        };
        let (min, max, count) = (
            get("SLURM_ARRAY_TASK_MIN")?,
            get("SLURM_ARRAY_TASK_MAX")?,
            get("SLURM_ARRAY_TASK_COUNT")?,
        );
        if let Some(m) = min.filter(|&m| m != 0) {
            return Err(format!(
                "--shard slurm: SLURM_ARRAY_TASK_MIN is {m}, not 0: task I of an array 0..N-1 is shard I/N, \
                 so the array must start at 0 (to re-run one task of an N-way array keep the array: \
                 `scontrol requeue JOBID_I`, or give --shard I/N)"
            ));
        }
        let n = match (max, count) {
            (Some(max), count) => {
                let n = max.checked_add(1).ok_or_else(|| {
                    format!("--shard slurm: SLURM_ARRAY_TASK_MAX={max} is too large")
                })?;
                if let Some(c) = count.filter(|&c| c != n) {
                    return Err(format!(
                        "--shard slurm: SLURM_ARRAY_TASK_COUNT is {c} but the array spans 0..{max} \
                         (SLURM_ARRAY_TASK_MIN..SLURM_ARRAY_TASK_MAX): it has a step or gaps, \
                         so some shards would never run; use --array=0-{max} or give --shard I/N"
                    ));
                }
                n
            }
            (None, Some(c)) => c,
            (None, None) => {
                return Err(
                    "--shard slurm: SLURM_ARRAY_TASK_ID is set but neither SLURM_ARRAY_TASK_MAX \
                     nor SLURM_ARRAY_TASK_COUNT is, so the array's size is unknown; give --shard I/N"
                        .into(),
                );
            }
        };
        Shard::new(id, n).map_err(|e| {
            format!("--shard slurm: SLURM_ARRAY_TASK_ID={id} of an array of {n} tasks: {e}")
        })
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
    fn slurm_arrays() {
        type Env = &'static [(&'static str, &'static str)];
        fn from(pairs: Env) -> Result<Shard, String> {
            Shard::from_slurm(|k| {
                pairs
                    .iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| v.to_string())
            })
        }
        fn ok(pairs: Env, index: u64, count: u64) {
            assert_eq!(from(pairs), Ok(Shard { index, count }), "{pairs:?}");
        }
        fn refused(pairs: Env, says: &str) {
            let e = from(pairs).unwrap_err();
            assert!(e.contains(says), "{pairs:?}: {e}");
        }
        const ID: &str = "SLURM_ARRAY_TASK_ID";
        const MIN: &str = "SLURM_ARRAY_TASK_MIN";
        const MAX: &str = "SLURM_ARRAY_TASK_MAX";
        const COUNT: &str = "SLURM_ARRAY_TASK_COUNT";
        ok(&[(ID, "2"), (MIN, "0"), (MAX, "3"), (COUNT, "4")], 2, 4);
        ok(&[(ID, "0"), (MIN, "0"), (MAX, "15")], 0, 16);
        ok(&[(ID, "5"), (COUNT, "6")], 5, 6);
        ok(&[(ID, "0"), (MIN, "0"), (MAX, "0"), (COUNT, "1")], 0, 1);
        refused(&[], "SLURM_ARRAY_TASK_ID is not set");
        refused(&[("SLURM_JOB_ID", "7")], "job 7 is not an array job");
        refused(
            &[(ID, "2"), (MIN, "2"), (MAX, "2")],
            "SLURM_ARRAY_TASK_MIN is 2",
        );
        refused(
            &[(ID, "4"), (MIN, "0"), (MAX, "12"), (COUNT, "4")],
            "step or gaps",
        );
        refused(&[(ID, "x"), (MAX, "3")], "SLURM_ARRAY_TASK_ID=`x`");
        refused(&[(ID, "1"), (MAX, "-3")], "SLURM_ARRAY_TASK_MAX=`-3`");
        refused(&[(ID, "1")], "size is unknown");
        refused(&[(ID, "4"), (COUNT, "4")], "not below the count 4");
        refused(&[(ID, "0"), (MAX, "18446744073709551615")], "too large");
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
