"""Speed of triaid against the Python AHRS packages, on one BROAD trial, in one process.

Not run in CI, and it installs nothing. Install the peers first, in the same environment as
triaid:

    pip install vqf ahrs imufusion
    python crates/python/bench/bench.py [TRIAL.csv.gz] [--repeat N]

Default trial: the vendored tests/data/05_undisturbed_slow_rotation_with_breaks_B.csv.gz
(59 212 samples at 285.7 Hz). Every filter gets the same arrays (gyr rad/s, acc m/s², mag
µT); triaid also runs on the magnetometer as the `triaid` command reads it (rows that are
not fresh set to NaN). Each call is timed with time.perf_counter after one warm-up call;
the table gives the median of --repeat calls (and the fastest) per trial and per sample.
The inclination RMSE (deg, over the `moving` rows with finite truth: the angle between the
true and the estimated vertical, whatever the peer's navigation frame) shows that each peer
was fed correctly. Prints a markdown table.
"""

import argparse
import os
import pathlib
import statistics
import sys
import time

# No filter here uses BLAS; OpenBLAS's idle threads would only spin on the shared cores.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import triaid  # noqa: E402

HERE = pathlib.Path(__file__).resolve()
DEFAULT_TRIAL = (
    HERE.parents[3] / "tests" / "data" / "05_undisturbed_slow_rotation_with_breaks_B.csv.gz"
)
G = 9.80665  # m/s² per g (imufusion takes g)


def rotation_z(q):
    """Third row of body_from_nav for nav_from_body q (w, x, y, z): nav z in body axes."""
    w, x, y, z = q.T
    return np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], 1)


def inclination_rmse(q_est, q_true, scored):
    """RMSE (deg) of the angle between estimated and true vertical in the body frame; the
    sign of the vertical is ignored, so ENU, NED and NWU estimates all qualify."""
    ok = scored & np.isfinite(q_est).all(1) & np.isfinite(q_true).all(1)
    c = np.abs(np.sum(rotation_z(q_est[ok]) * rotation_z(q_true[ok]), axis=1)).clip(0, 1)
    return float(np.degrees(np.sqrt(np.mean(np.arccos(c) ** 2))))


def timed(fn, repeat):
    fn()  # warm-up (imports, caches, page faults of the first allocation)
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times), min(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("trial", nargs="?", default=str(DEFAULT_TRIAL))
    ap.add_argument("--repeat", type=int, default=5, help="timed calls per filter (default 5)")
    ap.add_argument(
        "--slow-repeat", type=int, default=1, help="timed calls of the pure-Python peers"
    )
    args = ap.parse_args()

    fresh = triaid.read_recording(args.trial)  # as the `triaid` command reads it
    raw = triaid.read_recording(args.trial, mag_freshness="every-row")  # every row's value
    t, gyr, acc, mag = raw["t"], raw["gyr"], raw["acc"], raw["mag"]
    n = len(t)
    ts = float(np.median(np.diff(t)))
    truth, scored = raw["quat"], raw["moving"]

    rows = []

    def add(name, fn, quat_of, repeat):
        out, median, best = timed(fn, repeat)
        rows.append((name, median, best, inclination_rmse(quat_of(out), truth, scored)))

    add(
        '`triaid.run("eskf")`, mag as the CLI reads it',
        lambda: triaid.run("eskf", t, gyr, acc, fresh["mag"]),
        lambda o: o["quat"],
        args.repeat,
    )
    add(
        '`triaid.run("eskf")`, mag on every row',
        lambda: triaid.run("eskf", t, gyr, acc, mag),
        lambda o: o["quat"],
        args.repeat,
    )
    add(
        '`triaid.run("madgwick")`',
        lambda: triaid.run("madgwick", t, gyr, acc, mag),
        lambda o: o["quat"],
        args.repeat,
    )

    def triaid_loop():
        f = triaid.Filter("eskf")
        q = np.full((n, 4), np.nan)
        m = fresh["mag"]
        for k in range(n):
            f.update(t[k], gyr[k], acc[k], m[k])
            e = f.nav_from_body
            if e is not None:
                q[k] = e
        return q

    add(
        '`triaid.Filter("eskf").update`, Python loop',
        triaid_loop,
        lambda o: o,
        args.slow_repeat,
    )

    try:
        from vqf import VQF
    except ImportError:
        sys.exit("vqf is not installed: pip install vqf ahrs imufusion")
    gyr_c, acc_c, mag_c = (np.ascontiguousarray(a) for a in (gyr, acc, mag))
    add(
        "`vqf.VQF(Ts).updateBatch` (9D)",
        lambda: VQF(ts).updateBatch(gyr_c, acc_c, mag_c),
        lambda o: o["quat9D"],
        args.repeat,
    )

    from ahrs.filters import Madgwick

    add(
        "`ahrs.filters.Madgwick` (MARG)",
        lambda: Madgwick(gyr=gyr, acc=acc, mag=mag, frequency=1.0 / ts),
        lambda o: o.Q,
        args.slow_repeat,
    )

    import imufusion

    gyr_deg, acc_g = np.degrees(gyr), acc / G

    def fusion_loop():
        ahrs = imufusion.Ahrs()
        ahrs.set_sample_period(ts)  # imufusion 1.3: fixed period, update(gyr deg/s, acc g, mag)
        q = np.empty((n, 4))
        for k in range(n):
            ahrs.update(gyr_deg[k], acc_g[k], mag[k])
            q[k] = ahrs.get_quaternion()  # w, x, y, z
        return q

    add("`imufusion.Ahrs.update`, Python loop", fusion_loop, lambda o: o, args.slow_repeat)

    print(
        f"{pathlib.Path(args.trial).name}: {n} samples, {1 / ts:.1f} Hz; "
        f"median of {args.repeat} calls ({args.slow_repeat} for the Python loops)\n"
    )
    vqf_ms = next(r[1] for r in rows if r[0].startswith("`vqf"))
    print("| filter | ms per trial | fastest ms | ns per sample | vs VQF | inclination RMSE, deg |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, median, best, incl in rows:
        print(
            f"| {name} | {median * 1e3:.1f} | {best * 1e3:.1f} | {median / n * 1e9:.0f} "
            f"| {median / vqf_ms:.2f}x | {incl:.2f} |"
        )


if __name__ == "__main__":
    main()
