#!/usr/bin/env python3
"""Issue 14 item 3: `spinoff batch` over many small recordings against
`spinoff process` on one large one, as GB/s of input (input .npy bytes /
wall), side by side: each repetition runs every binary given, process then
batch, with default output options and with --no-csv --no-plot.

  scripts/batch_small_bench.py ARCHIVE LARGE_MANIFEST WORK_DIR REPS SPINOFF...

ARCHIVE: e.g. from scripts/small_archive.sh; LARGE_MANIFEST: e.g. the bench
recording bench-v1-64x4194304-f4-gm-2hz.toml (1.07 GB). Prints each run,
then per binary the medians (min–max) and batch/process."""
import os, shutil, statistics, subprocess, sys, time

archive, large, work, reps = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
bins = sys.argv[5:]
os.makedirs(work, exist_ok=True)
archive_bytes = sum(os.path.getsize(os.path.join(d, f))
                    for d, _, fs in os.walk(archive) for f in fs if f.endswith('.npy'))
large_bytes = sum(os.path.getsize(os.path.join(os.path.dirname(large), f))
                  for f in os.listdir(os.path.dirname(large))
                  if f.endswith('.npy') and f[:-4] == os.path.basename(large)[:-5])
print('uptime:', subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip())
print(f'archive: {archive_bytes} bytes of .npy; large: {large_bytes} bytes')
OPTS = {'default': [], '--no-csv --no-plot': ['--no-csv', '--no-plot']}
runs = {}
def run(b, cmd, out):
    shutil.rmtree(out, ignore_errors=True)
    t = time.perf_counter()
    subprocess.run([b] + cmd + ['--out', out], check=True, stdout=subprocess.DEVNULL)
    s = time.perf_counter() - t
    shutil.rmtree(out, ignore_errors=True)
    return s
for rep in range(reps):
    for b in bins:
        for key, opts in OPTS.items():
            for what, cmd, nbytes in [('process', ['process', '-q'] + opts + [large], large_bytes),
                                      ('batch', ['batch', '-q'] + opts + [archive], archive_bytes)]:
                s = run(b, cmd, os.path.join(work, what))
                gbs = nbytes / s / 1e9
                runs.setdefault((b, key, what), []).append(gbs)
                print(f'{b:24s} {what:7s} {key:18s} {s:7.3f} s {gbs:6.3f} GB/s', flush=True)
for b in bins:
    for key in OPTS:
        p, q = runs[(b, key, 'process')], runs[(b, key, 'batch')]
        pm, bm = statistics.median(p), statistics.median(q)
        print(f'{b}: {key:18s} process {pm:.3f} GB/s ({min(p):.3f}–{max(p):.3f}), '
              f'batch {bm:.3f} GB/s ({min(q):.3f}–{max(q):.3f}): batch/process {100 * bm / pm:.0f} %')
print('uptime:', subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip())
