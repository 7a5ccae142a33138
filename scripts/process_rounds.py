#!/usr/bin/env python3
"""`spinoff process` (default options) of OLD against NEW, interleaved: 5 rounds,
the order alternating, wall time of the whole command; medians with min-max
and NEW/OLD per recording.

  scripts/process_rounds.py OLD NEW MANIFEST...
"""
import subprocess, time, statistics, sys, shutil, os
old, new = sys.argv[1], sys.argv[2]
cases = sys.argv[3:]
rounds = 5
res = {(c, w): [] for c in cases for w in ('old', 'new')}
for r in range(rounds):
    for c in cases:
        for w, b in (('old', old), ('new', new)) if r % 2 == 0 else (('new', new), ('old', old)):
            out = os.path.join(os.environ.get('TMPDIR', '/tmp'), f'process-rounds-{w}')
            shutil.rmtree(out, ignore_errors=True)
            t = time.perf_counter()
            subprocess.run([b, 'process', c, '--out', out, '--quiet'], check=True)
            res[(c, w)].append(time.perf_counter() - t)
            shutil.rmtree(out, ignore_errors=True)
for c in cases:
    o, n = res[(c, 'old')], res[(c, 'new')]
    print(f"{os.path.basename(c)}: old median {statistics.median(o):.2f} s [{min(o):.2f}–{max(o):.2f}], new median {statistics.median(n):.2f} s [{min(n):.2f}–{max(n):.2f}], new/old {statistics.median(n)/statistics.median(o):.3f}")
