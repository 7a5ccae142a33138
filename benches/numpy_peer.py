#!/usr/bin/env python3
"""The numpy peer of `spinoff bench --vs-numpy`: the same per-revolution
products written the way a scientist would with numpy — vectorised over
samples, a Python loop over gyros only.

    python3 benches/numpy_peer.py MANIFEST.toml [--tilts]

Per gyro: rebuild the angle in f64 (np.unwrap for wrapped angles, cumsum for
rate and delta-angle input), the second difference y = D/4 at lags h and 2h,
then for every complete revolution (a row of an (K, n) reshape) the 2×2
least-squares fit y = C cos φ + S sin φ, its residual, the four quarter-phase
picks, and the rate offset. Whole even n only (the benchmark's case; a
fractional n is refused). Prints one JSON line: {"seconds": wall time from
after the imports to the last product, "bytes": input bytes, "gyros": G,
"revolutions": rows, "tilt_urad": per gyro [[C, S], ...] µrad (only with
--tilts)}.
"""

import json
import sys
import time
import tomllib
from pathlib import Path

import numpy as np


def scale_to_rad(m):
    unit = m["unit"]
    return {"rad": 1.0, "deg": np.pi / 180.0, "urad": 1e-6}.get(unit, m.get("counts_scale"))


def angle(x, m, fs):
    """The channel's angle in radians, f64."""
    s = scale_to_rad(m)
    q = m["quantity"]
    if q == "angle":
        theta = x.astype(np.float64) * s
        if m.get("wrap", False):
            theta = np.unwrap(theta)
        return theta
    if q == "rate":
        w = x.astype(np.float64) * s
        steps = 0.5 * (w[1:] + w[:-1]) / fs
        return np.concatenate(([0.0], np.cumsum(steps)))
    d = x.astype(np.float64) * s
    d[0] = 0.0
    return np.cumsum(d)


def gyro_products(theta, fs, rotation_hz, phase0_deg):
    n_float = fs / abs(rotation_hz)
    n = int(round(n_float))
    if abs(n_float - n) > 1e-9 * n_float or n % 2:
        raise SystemExit(f"numpy peer: n = {n_float} samples per revolution is not a whole even number")
    h = n // 2
    y = (theta[2 * h:] - 2.0 * theta[h:-h] + theta[:-2 * h]) / 4.0
    full = theta[2 * h:] - theta[:-2 * h]
    omega = 2.0 * np.pi * rotation_hz
    p0 = ((-np.radians(phase0_deg) * np.sign(rotation_hz)) % (2.0 * np.pi)) / (2.0 * np.pi) * n
    if p0 >= n:
        p0 = 0.0
    start = int(np.ceil(p0))
    k = (y.size - start) // n
    if k <= 0:
        return np.zeros((0, 2)), 0
    Y = y[start:start + k * n].reshape(k, n)
    R = full[start:start + k * n].reshape(k, n)
    phi = omega * (start + np.arange(n) - p0) / fs
    c, s = np.cos(phi), np.sin(phi)
    scc, sss, scs = c @ c, s @ s, c @ s
    syc, sys_ = Y @ c, Y @ s
    det = scc * sss - scs * scs
    C = (syc * sss - sys_ * scs) / det
    S = (sys_ * scc - syc * scs) / det
    resid = np.sqrt(np.mean((Y - np.outer(C, c) - np.outer(S, s)) ** 2, axis=1))
    # Quarter-phase picks, linear between the bracketing window starts.
    quarters = np.arange(4) if rotation_hz > 0 else (4 - np.arange(4)) % 4
    x = (p0 - start) + quarters * n / 4.0
    lo = np.floor(x).astype(int)
    frac = x - lo
    ok = lo + 1 < n
    picks = np.where(ok, Y[:, np.minimum(lo, n - 1)] * (1 - frac) + Y[:, np.minimum(lo + 1, n - 1)] * frac, np.nan)
    rate = R.mean(axis=1) * abs(rotation_hz)  # rad/s
    return np.stack([C, S], axis=1), (resid, picks, rate)


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    want_tilts = "--tilts" in sys.argv
    manifest = Path(args[0])
    t0 = time.perf_counter()
    m = tomllib.loads(manifest.read_text())
    data = np.load(manifest.parent / m["data"], mmap_mode="r")
    fs = float(m["sample_rate_hz"])
    gyro_major = m["layout"] == "gyro-major"
    tilts, rows = [], 0
    for g, gyro in enumerate(m["gyro"]):
        x = data[g] if gyro_major else data[:, g]
        theta = angle(x, m, fs)
        cs, _ = gyro_products(theta, fs, float(gyro["rotation_hz"]), float(gyro.get("phase0_deg", 0.0)))
        rows += len(cs)
        if want_tilts:
            tilts.append((cs * 1e6).tolist())
    seconds = time.perf_counter() - t0
    out = {"seconds": seconds, "bytes": int(data.nbytes), "gyros": len(m["gyro"]), "revolutions": rows}
    if want_tilts:
        out["tilt_urad"] = tilts
    print(json.dumps(out))


if __name__ == "__main__":
    main()
