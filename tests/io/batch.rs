//! `spinoff batch` and `spinoff merge` end to end, through the binary:
//! failure isolation, resumability, sharding, and a `kill -9` mid-batch.
//!
//! Archives are a few tiny simulated recordings (nav-fog, 100 Hz, seconds
//! long), so each test runs in well under a second of processing.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant, SystemTime};

use spinoff::sim::{SimConfig, simulate};

/// Simulates one recording into `dir` (`seed` changes the data, not its size).
fn recording(dir: &Path, seed: u64, rate_hz: f64, duration_s: f64) {
    let toml = format!(
        r#"
sensor = "nav-fog"
sample_rate_hz = 100.0
duration_s = {duration_s}
seed = {seed}
physics = "patent-eq1"
[site]
latitude_deg = 36.0
azimuth_deg = 0.0
[tilt]
x_urad = 40.0
z_urad = -25.0
[[gyro]]
name = "fwd"
rotation_hz = {rate_hz}
[[gyro]]
name = "rev"
rotation_hz = -{rate_hz}
[[pair]]
forward = "fwd"
reverse = "rev"
"#
    );
    let cfg = SimConfig::parse(Path::new("test.toml"), &toml).expect("config");
    simulate(&cfg).expect("simulate").write(dir).expect("write");
}

/// The recordings of the standard test archive, relative to it.
const RECORDINGS: [&str; 6] = [
    "2024/site-a/run1",
    "2024/site-a/run2",
    "2024/site-b/run1",
    "2025/run1",
    "2025/run2",
    "loose",
];

/// An archive of [`RECORDINGS`] (4 s each at 1 or 2 rotations/s).
fn archive(root: &Path) -> PathBuf {
    let a = root.join("archive");
    for (i, rel) in RECORDINGS.iter().enumerate() {
        recording(
            &a.join(rel),
            10 + i as u64,
            if i % 2 == 0 { 1.0 } else { 2.0 },
            4.0,
        );
    }
    // Not recordings: a stray file, an empty folder, a hidden folder.
    fs::write(a.join("2024/README.txt"), b"field notes").unwrap();
    fs::create_dir_all(a.join("2025/empty")).unwrap();
    fs::create_dir_all(a.join(".git")).unwrap();
    fs::copy(a.join("loose/manifest.toml"), a.join(".git/manifest.toml")).unwrap();
    a
}

/// `spinoff --quiet merge OUT`.
fn merge(out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spinoff"))
        .args(["--quiet", "merge"])
        .arg(out)
        .output()
        .unwrap()
}

/// `spinoff --quiet batch ARCHIVE -o OUT --backend cpu EXTRA...`.
fn batch(archive: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_spinoff"));
    c.args(["--quiet", "batch"])
        .arg(archive)
        .arg("-o")
        .arg(out)
        .args(extra);
    if !extra.contains(&"--backend") {
        c.args(["--backend", "cpu"]);
    }
    // The row CSVs too (a batch writes them only when asked): what these
    // tests compare between runs.
    if !extra.contains(&"--no-csv") {
        c.arg("--csv");
    }
    c.output().unwrap()
}

fn code(o: &Output) -> i32 {
    o.status.code().unwrap_or(-1)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `batch.json` (or a shard's report) as JSON.
fn report(out: &Path, name: &str) -> serde_json::Value {
    let text = fs::read(out.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    serde_json::from_slice(&text).unwrap()
}

/// Recording → status, from a report.
fn statuses(report: &serde_json::Value) -> BTreeMap<String, String> {
    report["recordings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["recording"].as_str().unwrap().to_string(),
                r["status"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

fn all(status: &str, names: &[&str]) -> BTreeMap<String, String> {
    names
        .iter()
        .map(|n| (n.to_string(), status.to_string()))
        .collect()
}

/// Every file under `root` (relative path → bytes), hidden ones included.
fn files(root: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p
                    .strip_prefix(root)
                    .unwrap()
                    .to_string_lossy()
                    .replace('\\', "/");
                out.insert(rel, fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// Every file's modification time under `root`.
fn mtimes(root: &Path) -> BTreeMap<String, SystemTime> {
    files(root)
        .into_keys()
        .map(|rel| {
            let t = fs::metadata(root.join(&rel)).unwrap().modified().unwrap();
            (rel, t)
        })
        .collect()
}

/// `revolutions.csv` of every recording under `out`.
fn revolutions(out: &Path) -> BTreeMap<String, Vec<u8>> {
    files(out)
        .into_iter()
        .filter(|(rel, _)| rel.ends_with("/revolutions.csv"))
        .collect()
}

/// Hidden entries anywhere under `root` (leftovers of interrupted writes).
fn hidden(root: &Path) -> Vec<String> {
    files(root)
        .into_keys()
        .filter(|rel| rel.split('/').any(|c| c.starts_with('.')))
        .collect()
}

fn copy_tree(from: &Path, to: &Path) {
    for (rel, bytes) in files(from) {
        let dest = to.join(&rel);
        fs::create_dir_all(dest.parent().unwrap()).unwrap();
        fs::write(dest, bytes).unwrap();
    }
}

#[test]
fn a_broken_recording_is_reported_and_the_rest_are_done() {
    let root = tempfile::tempdir().unwrap();
    let a = archive(root.path());
    // A bad header and a truncated data file.
    let bad = a.join("2024/site-b/broken");
    recording(&bad, 1, 1.0, 4.0);
    fs::write(bad.join("data.npy"), b"this is not a .npy file").unwrap();
    let short = a.join("2025/truncated");
    recording(&short, 2, 1.0, 4.0);
    let bytes = fs::read(short.join("data.npy")).unwrap();
    fs::write(short.join("data.npy"), &bytes[..bytes.len() / 2]).unwrap();
    let before = files(&a);
    let before_times = mtimes(&a);

    let out = root.path().join("out");
    let o = batch(&a, &out, &[]);
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("2024/site-b/broken") && err.contains("data.npy"),
        "{err}"
    );
    assert!(err.contains("2025/truncated"), "{err}");

    let r = report(&out, "batch.json");
    let mut want = all("done", &RECORDINGS);
    want.insert("2024/site-b/broken".into(), "failed".into());
    want.insert("2025/truncated".into(), "failed".into());
    assert_eq!(statuses(&r), want);
    assert_eq!(r["totals"]["done"]["recordings"], 6);
    assert_eq!(r["totals"]["failed"]["recordings"], 2);
    assert!(r["totals"]["done"]["bytes"].as_u64().unwrap() > 0);
    for rec in r["recordings"].as_array().unwrap() {
        if rec["status"] == "failed" {
            let reason = rec["reason"].as_str().unwrap();
            assert!(reason.contains("data.npy"), "names the file: {reason}");
        }
    }
    for rel in RECORDINGS {
        for f in [
            "revolutions.csv",
            "revolutions.npy",
            "summary.json",
            "identity.json",
            "tilt.svg",
        ] {
            assert!(out.join(rel).join(f).is_file(), "{rel}/{f}");
        }
    }
    assert!(
        !out.join("2024/site-b/broken").exists(),
        "no half-result for a failure"
    );
    assert!(hidden(&out).is_empty(), "{:?}", hidden(&out));

    // archive.csv: a row per gyro and per pair of every done recording.
    let table = fs::read_to_string(out.join("archive.csv")).unwrap();
    let lines: Vec<&str> = table.lines().collect();
    assert!(lines[0].starts_with(
        "recording,kind,name,rotation_hz,revolutions,tilt_z_urad_mean,tilt_z_urad_std"
    ));
    assert_eq!(lines.len(), 1 + 3 * RECORDINGS.len(), "{table}");
    assert!(
        lines[1].starts_with("2024/site-a/run1,gyro,fwd,1.0,"),
        "{}",
        lines[1]
    );
    assert!(
        lines[3].starts_with("2024/site-a/run1,pair,fwd/rev,1.0,"),
        "{}",
        lines[3]
    );

    // The archive was only read.
    assert_eq!(files(&a), before);
    assert_eq!(mtimes(&a), before_times);
}

#[test]
fn reruns_skip_and_redo_exactly_what_changed() {
    let root = tempfile::tempdir().unwrap();
    let a = archive(root.path());
    let out = root.path().join("out");
    let o = batch(&a, &out, &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let first = revolutions(&out);
    assert_eq!(first.len(), RECORDINGS.len());

    // A finished archive: nothing to do, and it says so.
    let untouched = mtimes(&out.join("2025"));
    let o = Command::new(env!("CARGO_BIN_EXE_spinoff"))
        .arg("batch")
        .arg(&a)
        .arg("-o")
        .arg(&out)
        .args(["--backend", "cpu", "--csv"])
        .stderr(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(code(&o), 0);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("nothing to do"), "{stdout}");
    assert_eq!(
        statuses(&report(&out, "batch.json")),
        all("skipped", &RECORDINGS)
    );
    assert_eq!(
        mtimes(&out.join("2025")),
        untouched,
        "skipped results are not rewritten"
    );

    // New data in one recording (same size, new content and time): exactly it is redone.
    recording(&a.join("2025/run1"), 99, 2.0, 4.0);
    let o = batch(&a, &out, &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let mut want = all("skipped", &RECORDINGS);
    want.insert("2025/run1".into(), "done".into());
    assert_eq!(statuses(&report(&out, "batch.json")), want);
    let second = revolutions(&out);
    for (rel, bytes) in &first {
        assert_eq!(
            rel.starts_with("2025/run1/"),
            second[rel] != *bytes,
            "{rel}"
        );
    }

    // An option that changes the results' bytes redoes everything.
    let o = batch(&a, &out, &["--backend", "reference"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(
        statuses(&report(&out, "batch.json")),
        all("done", &RECORDINGS)
    );
    let o = batch(&a, &out, &["--no-plot"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(
        statuses(&report(&out, "batch.json")),
        all("done", &RECORDINGS)
    );
    assert!(!out.join("loose/tilt.svg").exists());
    let o = batch(&a, &out, &["--no-plot"]);
    assert_eq!(
        statuses(&report(&out, "batch.json")),
        all("skipped", &RECORDINGS),
        "{}",
        stderr(&o)
    );

    // An edited manifest is a changed input.
    let m = a.join("loose/manifest.toml");
    let text = fs::read_to_string(&m).unwrap();
    fs::write(&m, format!("{text}\n# re-checked\n")).unwrap();
    batch(&a, &out, &["--no-plot"]);
    let mut want = all("skipped", &RECORDINGS);
    want.insert("loose".into(), "done".into());
    assert_eq!(statuses(&report(&out, "batch.json")), want);
}

#[test]
fn rehash_judges_content_not_times() {
    let root = tempfile::tempdir().unwrap();
    let a = archive(root.path());
    let out = root.path().join("out");
    assert_eq!(code(&batch(&a, &out, &["--rehash"])), 0);
    let id: serde_json::Value =
        serde_json::from_slice(&fs::read(out.join("loose/identity.json")).unwrap()).unwrap();
    assert_eq!(id["inputs"][0]["xxh64"].as_str().unwrap().len(), 16, "{id}");

    // New times, same content (an archive copied without keeping times):
    // a quick run would redo it; --rehash recognises it and records the time.
    let data = a.join("2025/run2/data.npy");
    let f = fs::File::options().write(true).open(&data).unwrap();
    f.set_modified(SystemTime::now() + Duration::from_secs(3600))
        .unwrap();
    drop(f);
    assert_eq!(code(&batch(&a, &out, &["--rehash"])), 0);
    assert_eq!(
        statuses(&report(&out, "batch.json")),
        all("skipped", &RECORDINGS)
    );
    assert_eq!(code(&batch(&a, &out, &[])), 0);
    assert_eq!(
        statuses(&report(&out, "batch.json")),
        all("skipped", &RECORDINGS)
    );

    // New content under the old time and size: only --rehash sees it.
    let data = a.join("2024/site-a/run2/data.npy");
    let time = fs::metadata(&data).unwrap().modified().unwrap();
    let mut bytes = fs::read(&data).unwrap();
    let last = bytes.len() - 3;
    bytes[last] ^= 0x40;
    fs::write(&data, &bytes).unwrap();
    let f = fs::File::options().write(true).open(&data).unwrap();
    f.set_modified(time).unwrap();
    drop(f);
    assert_eq!(code(&batch(&a, &out, &[])), 0);
    assert_eq!(
        statuses(&report(&out, "batch.json")),
        all("skipped", &RECORDINGS)
    );
    assert_eq!(code(&batch(&a, &out, &["--rehash"])), 0);
    let mut want = all("skipped", &RECORDINGS);
    want.insert("2024/site-a/run2".into(), "done".into());
    assert_eq!(statuses(&report(&out, "batch.json")), want);
}

#[test]
fn shards_partition_the_archive_and_merge_to_the_unsharded_run() {
    let root = tempfile::tempdir().unwrap();
    let a = archive(root.path());
    let full = root.path().join("full");
    assert_eq!(code(&batch(&a, &full, &[])), 0);

    // Three machines, three output folders, then copied together.
    let n = 3;
    let merged = root.path().join("merged");
    let mut owner: BTreeMap<String, u32> = BTreeMap::new();
    for i in 0..n {
        let out = root.path().join(format!("shard{i}"));
        let shard = format!("{i}/{n}");
        let o = batch(&a, &out, &["--shard", &shard]);
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        let name = format!("batch.shard-{i}-of-{n}.json");
        let r = report(&out, &name);
        assert_eq!(r["archive_recordings"], RECORDINGS.len());
        for (rec, status) in statuses(&r) {
            assert_eq!(status, "done");
            assert!(
                owner.insert(rec.clone(), i).is_none(),
                "{rec} in two shards"
            );
        }
        assert!(
            !out.join("archive.csv").exists(),
            "a shard leaves archive.csv to merge"
        );
        copy_tree(&out, &merged);
    }
    let names: Vec<&String> = owner.keys().collect();
    assert_eq!(
        names,
        RECORDINGS.iter().collect::<Vec<_>>(),
        "the shards cover the archive exactly"
    );
    assert!(
        owner
            .values()
            .collect::<std::collections::BTreeSet<_>>()
            .len()
            > 1,
        "{owner:?}"
    );

    let o = merge(&merged);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(
        fs::read(merged.join("archive.csv")).unwrap(),
        fs::read(full.join("archive.csv")).unwrap()
    );
    assert_eq!(revolutions(&merged), revolutions(&full));

    // The same shards writing into one shared folder (a cluster file system).
    let shared = root.path().join("shared");
    for i in 0..n {
        let shard = format!("{i}/{n}");
        assert_eq!(code(&batch(&a, &shared, &["--shard", &shard])), 0);
    }
    assert_eq!(code(&merge(&shared)), 0);
    assert_eq!(
        fs::read(shared.join("archive.csv")).unwrap(),
        fs::read(full.join("archive.csv")).unwrap()
    );
    assert_eq!(revolutions(&shared), revolutions(&full));

    // Bad shard specifications are usage errors.
    for bad in ["3/3", "1/0", "x/2", "2"] {
        let o = batch(&a, &root.path().join("never"), &["--shard", bad]);
        assert_eq!(code(&o), 2, "{bad}: {}", stderr(&o));
    }
    assert!(!root.path().join("never").exists());
}

/// `spinoff --quiet batch ARCHIVE -o OUT --backend cpu EXTRA...` with only
/// the Slurm variables `env` (any of the caller's are removed).
fn batch_in_slurm(archive: &Path, out: &Path, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_spinoff"));
    c.args(["--quiet", "batch"])
        .arg(archive)
        .arg("-o")
        .arg(out)
        .args(["--backend", "cpu", "--csv"])
        .args(extra);
    for (k, _) in std::env::vars_os() {
        if k.to_string_lossy().starts_with("SLURM_") {
            c.env_remove(k);
        }
    }
    c.envs(env.iter().copied()).output().unwrap()
}

#[test]
fn shard_slurm_and_jobs_follow_the_array_task() {
    let root = tempfile::tempdir().unwrap();
    let a = archive(root.path());
    let never = root.path().join("never");

    // Outside an array job: a usage error that says why, and nothing written.
    for (env, says) in [
        (&[][..], "SLURM_ARRAY_TASK_ID is not set"),
        (
            &[("SLURM_JOB_ID", "7")][..],
            "Slurm job 7 is not an array job",
        ),
        (
            &[
                ("SLURM_ARRAY_TASK_ID", "x"),
                ("SLURM_ARRAY_TASK_COUNT", "3"),
            ][..],
            "SLURM_ARRAY_TASK_ID=`x` is not a non-negative integer",
        ),
        (
            // One task re-submitted alone (`sbatch --array=2`): an array 2..2.
            &[
                ("SLURM_ARRAY_TASK_ID", "2"),
                ("SLURM_ARRAY_TASK_MIN", "2"),
                ("SLURM_ARRAY_TASK_MAX", "2"),
                ("SLURM_ARRAY_TASK_COUNT", "1"),
            ][..],
            "SLURM_ARRAY_TASK_MIN is 2, not 0",
        ),
        (
            &[
                ("SLURM_ARRAY_TASK_ID", "3"),
                ("SLURM_ARRAY_TASK_COUNT", "3"),
            ][..],
            "not below the count 3",
        ),
    ] {
        let o = batch_in_slurm(&a, &never, &["--shard", "slurm"], env);
        assert_eq!(code(&o), 2, "{env:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{env:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    }
    #[cfg(unix)]
    {
        // A value that is not UTF-8 is a bad value, not a missing one.
        use std::os::unix::ffi::OsStrExt;
        let o = Command::new(env!("CARGO_BIN_EXE_spinoff"))
            .args(["--quiet", "batch"])
            .arg(&a)
            .arg("-o")
            .arg(&never)
            .args(["--backend", "cpu", "--shard", "slurm"])
            .env("SLURM_ARRAY_TASK_ID", std::ffi::OsStr::from_bytes(b"1\xff"))
            .env("SLURM_ARRAY_TASK_COUNT", "3")
            .output()
            .unwrap();
        assert_eq!(code(&o), 2, "{}", stderr(&o));
        assert!(
            stderr(&o).contains("SLURM_ARRAY_TASK_ID=`1\u{fffd}` is not"),
            "{}",
            stderr(&o)
        );
    }
    assert!(!never.exists());

    // In an array task: the shard of I/N, from MIN/MAX or from COUNT alone.
    let fixed = root.path().join("fixed");
    assert_eq!(code(&batch(&a, &fixed, &["--shard", "1/3"])), 0);
    let want = statuses(&report(&fixed, "batch.shard-1-of-3.json"));
    for env in [
        &[
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_MAX", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ][..],
        &[
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ][..],
    ] {
        let out = root.path().join(format!("slurm{}", env.len()));
        let o = batch_in_slurm(&a, &out, &["--shard", "slurm"], env);
        assert_eq!(code(&o), 0, "{env:?}: {}", stderr(&o));
        let r = report(&out, "batch.shard-1-of-3.json");
        assert_eq!(r["shard"], serde_json::json!({"index": 1, "count": 3}));
        assert_eq!(statuses(&r), want);
    }

    // --jobs defaults to SLURM_CPUS_PER_TASK; --jobs itself wins.
    let jobs = |name: &str, extra: &[&str], env: &[(&str, &str)]| {
        let out = root.path().join(name);
        let mut env = env.to_vec();
        env.push(("RAYON_NUM_THREADS", "4"));
        let o = batch_in_slurm(&a, &out, extra, &env);
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        report(&out, "batch.json")["jobs"].as_u64().unwrap()
    };
    assert_eq!(jobs("j-default", &[], &[]), 4);
    assert_eq!(jobs("j-slurm", &[], &[("SLURM_CPUS_PER_TASK", "1")]), 1);
    assert_eq!(
        jobs("j-given", &["--jobs", "3"], &[("SLURM_CPUS_PER_TASK", "1")]),
        3
    );
    let o = batch_in_slurm(&a, &never, &[], &[("SLURM_CPUS_PER_TASK", "0")]);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("SLURM_CPUS_PER_TASK=`0`"),
        "{}",
        stderr(&o)
    );
    assert!(!never.exists());
}

#[test]
fn results_do_not_depend_on_threads_or_jobs() {
    let root = tempfile::tempdir().unwrap();
    let a = archive(root.path());
    let run = |name: &str, threads: &str, jobs: &str| {
        let out = root.path().join(name);
        let o = Command::new(env!("CARGO_BIN_EXE_spinoff"))
            .args(["--quiet", "batch"])
            .arg(&a)
            .arg("-o")
            .arg(&out)
            .args(["--backend", "cpu", "--jobs", jobs])
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        let r = report(&out, "batch.json");
        assert_eq!(r["threads"].as_u64().unwrap().to_string(), threads);
        assert_eq!(r["jobs"].as_u64().unwrap().to_string(), jobs);
        out
    };
    let one = run("one", "1", "1");
    let many = run("many", "4", "3");
    assert_eq!(revolutions(&one), revolutions(&many));
    let npy = |out: &Path| {
        files(out)
            .into_iter()
            .filter(|(rel, _)| rel.ends_with(".npy") || rel.ends_with("pairs.csv"))
            .collect::<BTreeMap<_, _>>()
    };
    assert_eq!(npy(&one), npy(&many));
    assert_eq!(
        fs::read(one.join("archive.csv")).unwrap(),
        fs::read(many.join("archive.csv")).unwrap()
    );
}

#[test]
fn a_kill_9_mid_batch_then_a_rerun_gives_the_clean_results() {
    let root = tempfile::tempdir().unwrap();
    let a = root.path().join("archive");
    let names: Vec<String> = (0..12).map(|i| format!("day{}/run{i:02}", i / 4)).collect();
    for (i, rel) in names.iter().enumerate() {
        recording(&a.join(rel), 100 + i as u64, 1.0, 20.0);
    }
    let clean = root.path().join("clean");
    assert_eq!(code(&batch(&a, &clean, &["--jobs", "1"])), 0);

    let out = root.path().join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_spinoff"))
        .args(["--quiet", "batch"])
        .arg(&a)
        .arg("-o")
        .arg(&out)
        .args(["--backend", "cpu", "--jobs", "1", "--csv"])
        // Each recording committed on its own, so the kill lands between
        // commits (grouped commits: `grouped_commits_equal_one_by_one…`).
        .env("SPINOFF_COMMIT_EVERY_S", "0")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill (SIGKILL on unix) as soon as the first recording is complete.
    let first = out.join(&names[0]).join("identity.json");
    let deadline = Instant::now() + Duration::from_secs(60);
    while !first.exists() && Instant::now() < deadline {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    child.kill().ok();
    child.wait().unwrap();
    let finished = out.join("batch.json").exists();
    if finished {
        eprintln!(
            "note: the batch finished before the kill landed; the crash leftovers below are staged by hand"
        );
    }

    // Whatever the kill interrupted, every visible results folder is complete.
    let visible: Vec<&String> = names.iter().filter(|n| out.join(n).exists()).collect();
    for rel in &visible {
        let dir = out.join(rel);
        for f in [
            "identity.json",
            "summary.json",
            "revolutions.csv",
            "revolutions.npy",
        ] {
            assert!(dir.join(f).is_file(), "{rel} is visible but lacks {f}");
        }
        assert_eq!(
            fs::read(dir.join("revolutions.csv")).unwrap(),
            fs::read(clean.join(rel).join("revolutions.csv")).unwrap()
        );
    }
    assert!(!finished || visible.len() == names.len());
    eprintln!(
        "killed with {} of {} recordings complete",
        visible.len(),
        names.len()
    );

    // What a crash in the middle of a write leaves, staged for a recording
    // either way: a half-written hidden staging folder, and an .old one.
    let last = out.join(&names[11]);
    fs::create_dir_all(last.parent().unwrap()).unwrap();
    let _ = fs::remove_dir_all(&last);
    let stale = last.parent().unwrap().join(".run11.tmp-4242-17");
    fs::create_dir_all(&stale).unwrap();
    fs::write(stale.join("revolutions.csv"), b"gyro,revol").unwrap();
    fs::create_dir_all(
        last.parent()
            .unwrap()
            .join("..run11.tmp-4242-17.tmp-4242-18"),
    )
    .unwrap();

    let o = batch(&a, &out, &["--jobs", "1"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let r = report(&out, "batch.json");
    let st = statuses(&r);
    assert_eq!(st.len(), names.len());
    assert_eq!(st[&names[11]], "done");
    for rel in &visible {
        if **rel != names[11] {
            assert_eq!(st[*rel], "skipped", "{rel} was complete before the kill");
        }
    }
    assert_eq!(revolutions(&out), revolutions(&clean));
    assert_eq!(
        fs::read(out.join("archive.csv")).unwrap(),
        fs::read(clean.join("archive.csv")).unwrap()
    );
    assert!(hidden(&out).is_empty(), "leftovers: {:?}", hidden(&out));
}

#[test]
fn refuses_to_write_into_the_archive_and_odd_layouts_fail_alone() {
    let root = tempfile::tempdir().unwrap();
    let a = archive(root.path());
    let before = files(&a);
    for out in [a.join("results"), a.clone(), root.path().to_path_buf()] {
        let o = batch(&a, &out, &[]);
        assert_eq!(code(&o), 2, "{}: {}", out.display(), stderr(&o));
        assert!(stderr(&o).contains("inside"), "{}", stderr(&o));
    }
    assert_eq!(files(&a), before, "nothing written into the archive");
    let o = batch(&root.path().join("nowhere"), &root.path().join("out"), &[]);
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    assert!(stderr(&o).contains("nowhere"), "{}", stderr(&o));

    // A recording inside another recording's folder would put its results
    // inside the other's: it alone fails, naming both.
    recording(&a.join("2025/run1/calibration"), 5, 1.0, 4.0);
    let out = root.path().join("out");
    let o = batch(&a, &out, &[]);
    assert_eq!(code(&o), 1);
    let st = statuses(&report(&out, "batch.json"));
    assert_eq!(st["2025/run1/calibration"], "failed");
    assert_eq!(
        st.values().filter(|s| *s == "done").count(),
        RECORDINGS.len()
    );
    assert!(
        stderr(&o).contains("inside the recording `2025/run1`"),
        "{}",
        stderr(&o)
    );

    // A foreign folder where results would go is refused, not replaced.
    fs::remove_dir_all(out.join("loose")).unwrap();
    fs::create_dir_all(out.join("loose")).unwrap();
    fs::write(out.join("loose/thesis.tex"), b"precious").unwrap();
    let o = batch(&a, &out, &[]);
    assert_eq!(code(&o), 1);
    assert_eq!(
        statuses(&report(&out, "batch.json"))["loose"],
        "failed",
        "{}",
        stderr(&o)
    );
    assert_eq!(fs::read(out.join("loose/thesis.tex")).unwrap(), b"precious");
}

/// The same batch with `SPINOFF_COMMIT_EVERY_S` (and extra arguments).
fn batch_committing(archive: &Path, out: &Path, every_s: &str, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spinoff"))
        .args(["--quiet", "batch"])
        .arg(archive)
        .arg("-o")
        .arg(out)
        .args(["--backend", "cpu"])
        .args(extra)
        .env("SPINOFF_COMMIT_EVERY_S", every_s)
        .output()
        .unwrap()
}

/// Every file of a batch output but its report (which holds timings).
fn results_files(out: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut f = files(out);
    f.remove("batch.json");
    // summary.json holds timings and paths; its numbers reach archive.csv,
    // compared whole.
    f.retain(|rel, _| !rel.ends_with("summary.json"));
    f
}

#[test]
fn grouped_commits_equal_one_by_one_and_a_crash_before_a_commit_is_redone() {
    let root = tempfile::tempdir().unwrap();
    let a = archive(root.path());
    // One recording per commit, sequential, against one group of all six
    // committed by whichever of 3 concurrent jobs fills it, and groups of
    // a few.
    let one_by_one = root.path().join("one");
    let o = batch_committing(&a, &one_by_one, "0", &["--jobs", "1"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let want = results_files(&one_by_one);
    assert_eq!(
        want.keys().filter(|k| k.ends_with("identity.json")).count(),
        RECORDINGS.len()
    );
    for (name, every_s, jobs) in [("grouped", "1000", "3"), ("few", "0.01", "2")] {
        let out = root.path().join(name);
        let o = batch_committing(&a, &out, every_s, &["--jobs", jobs]);
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        assert_eq!(
            statuses(&report(&out, "batch.json")),
            all("done", &RECORDINGS)
        );
        assert_eq!(results_files(&out), want, "{name}");
        assert!(hidden(&out).is_empty(), "{:?}", hidden(&out));
    }

    // A crash before a group's commit: its recordings are in hidden staging
    // folders (made here as a staging write leaves them), the committed
    // ones are in place. The re-run redoes exactly the uncommitted ones.
    let out = root.path().join("grouped");
    let uncommitted = ["2024/site-a/run2", "2025/run1"];
    for rel in uncommitted {
        let dir = out.join(rel);
        let stage = dir.parent().unwrap().join(format!(
            ".{}.tmp-4242-99",
            dir.file_name().unwrap().to_string_lossy()
        ));
        fs::rename(&dir, &stage).unwrap();
        fs::remove_file(stage.join("summary.json")).unwrap();
    }
    let o = batch_committing(&a, &out, "1000", &["--jobs", "2"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let mut st = all("skipped", &RECORDINGS);
    for rel in uncommitted {
        st.insert(rel.to_string(), "done".to_string());
    }
    assert_eq!(statuses(&report(&out, "batch.json")), st);
    assert_eq!(results_files(&out), want);
    assert!(hidden(&out).is_empty(), "{:?}", hidden(&out));

    // A bad value is refused before anything is written.
    let never = root.path().join("never");
    let o = batch_committing(&a, &never, "soon", &[]);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("SPINOFF_COMMIT_EVERY_S=`soon`"),
        "{}",
        stderr(&o)
    );
    assert!(!never.exists());
}

/// A batch writes lean rows and no row CSV unless asked (an archive's
/// results stay a small part of it), says so in each summary.json, and a
/// rerun with other output options redoes what it wrote.
#[test]
fn a_batch_is_lean_unless_asked_and_its_options_are_part_of_the_identity() {
    let root = tempfile::tempdir().unwrap();
    let a = archive(root.path());
    let out = root.path().join("out");
    let plain = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_spinoff"))
            .args(["--quiet", "batch"])
            .arg(&a)
            .arg("-o")
            .arg(&out)
            .args(["--backend", "cpu"])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = plain(&[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let written = files(&out);
    let summaries: Vec<&String> = written
        .keys()
        .filter(|k| k.ends_with("/summary.json"))
        .collect();
    assert!(!summaries.is_empty());
    assert!(
        !written
            .keys()
            .any(|k| k.ends_with("/revolutions.csv") || k.ends_with("/pairs.csv")),
        "{:?}",
        written.keys().collect::<Vec<_>>()
    );
    // The npy header (a few hundred bytes of text after the magic) names the fields.
    let header =
        |bytes: &[u8]| String::from_utf8_lossy(&bytes[..4096.min(bytes.len())]).into_owned();
    for k in written.keys().filter(|k| k.ends_with("/revolutions.npy")) {
        assert!(
            !header(&written[k]).contains("tilt_z_q0_urad"),
            "{k} is not the lean row"
        );
    }
    for k in &summaries {
        let v: serde_json::Value = serde_json::from_slice(&written[*k]).unwrap();
        assert_eq!(v["outputs"]["revolutions_csv"], "skipped", "{k}");
        assert_eq!(v["outputs"]["csv_row_limit"], 0, "{k}");
    }
    // The same options again: nothing to do; --csv or --full: every recording redone.
    assert!(
        statuses(&report(&out, "batch.json"))
            .values()
            .all(|s| s == "done")
    );
    let o = plain(&[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(
        statuses(&report(&out, "batch.json"))
            .values()
            .all(|s| s == "skipped")
    );
    for extra in [&["--csv"][..], &["--csv", "--full"][..]] {
        let o = plain(extra);
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        assert!(
            statuses(&report(&out, "batch.json"))
                .values()
                .all(|s| s == "done"),
            "{extra:?}"
        );
    }
    let written = files(&out);
    assert_eq!(
        written
            .keys()
            .filter(|k| k.ends_with("/revolutions.csv"))
            .count(),
        summaries.len()
    );
    for k in written.keys().filter(|k| k.ends_with("/revolutions.npy")) {
        assert!(
            header(&written[k]).contains("tilt_z_q0_urad"),
            "{k} is not the full row"
        );
    }
}
