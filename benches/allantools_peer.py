#!/usr/bin/env python3
"""allantools peer for `spinoff bench --vs-allantools`.

Times allantools' overlapping Allan deviation on every channel of a
gyro-major .npy recording (angle samples = phase data), the way a lab would
loop it: load the channel as float64, `allantools.oadev(x, rate, taus=...)`.
Prints one JSON line: {"seconds": ..., "channels": ..., "taus": ...}.

    python3 benches/allantools_peer.py data.npy --rate 100 --taus octave
"""
import argparse
import json
import time

import numpy as np
import allantools


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("npy")
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--taus", default="octave", choices=["octave", "decade", "all"])
    a = ap.parse_args()
    arr = np.load(a.npy, mmap_mode="r")
    if arr.ndim == 1:
        arr = arr[None, :]
    t0 = time.perf_counter()
    n_taus = 0
    for g in range(arr.shape[0]):
        x = np.asarray(arr[g], dtype=np.float64)
        taus, dev, err, ns = allantools.oadev(x, rate=a.rate, data_type="phase", taus=a.taus)
        n_taus = len(taus)
    seconds = time.perf_counter() - t0
    print(json.dumps({"seconds": seconds, "channels": int(arr.shape[0]), "taus": n_taus}))


if __name__ == "__main__":
    main()
