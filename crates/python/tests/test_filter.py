"""Filter and run: per-sample and batch calls agree, bad input raises ValueError naming the
array, row and time, and a failed call leaves the filter as it was."""

import threading
import time

import numpy as np
import pytest

import triaid

from conftest import short

N = 3000  # about 10 s of the trial, enough to initialise and fuse everything

ESTIMATES = ("quat", "bias", "std")


def args(d):
    return d["t"], d["gyr"], d["acc"], d["mag"]


def rs(x):
    """A time as the Rust messages print it (shortest round trip, no exponent, `0` not `0.0`)."""
    x = float(x)
    return str(int(x)) if x == int(x) else repr(x)


def same_status(a, b):
    """Status dicts are equal (their innovations are arrays)."""
    assert {k: v for k, v in a.items() if k != "outcomes"} == {
        k: v for k, v in b.items() if k != "outcomes"
    }
    assert a["outcomes"].keys() == b["outcomes"].keys()
    for kind, o in a["outcomes"].items():
        p = b["outcomes"][kind]
        assert o.keys() == p.keys()
        for k in o:
            np.testing.assert_array_equal(o[k], p[k])


def assert_same_run(a, b):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.fixture(scope="module")
def part(trial):
    return short(trial, N)


@pytest.mark.parametrize("name", triaid.VARIANTS)
def test_update_loop_equals_run(part, name):
    want = triaid.run(name, *args(part))
    f = triaid.Filter(name)
    quat, bias, std, accepted = [], [], [], []
    for k in range(N):
        mag = part["mag"][k]
        ok = f.update(part["t"][k], part["gyr"][k], part["acc"][k], mag)
        status = f.status
        assert status["accepted"] is ok and status["t"] == part["t"][k]
        accepted.append(ok)
        q, b, c = f.nav_from_body, f.bias, f.covariance
        quat.append(q if q is not None else np.full(4, np.nan))
        bias.append(b if b is not None else np.full(3, np.nan))
        std.append(np.sqrt(np.maximum(np.diag(c), 0)) if c is not None else np.full(3, np.nan))
        same_status(status, f.status)  # reading it twice gives the same
    np.testing.assert_array_equal(np.array(quat), want["quat"])
    np.testing.assert_array_equal(np.array(bias), want["bias"])
    np.testing.assert_array_equal(np.array(std), want["std"])
    np.testing.assert_array_equal(np.array(accepted), want["accepted"])
    assert want["initialised"][-1]


def test_batches_in_chunks_equal_one_run(part):
    want = triaid.run("eskf", *args(part), full_covariance=True)
    f = triaid.Filter("eskf")
    chunks = [f.update_batch(*args(short_slice(part, a, b)), full_covariance=True)
              for a, b in [(0, 1), (1, 700), (700, 701), (701, N)]]
    got = {k: np.concatenate([c[k] for c in chunks]) for k in want}
    assert_same_run(got, want)
    # The last row's covariance is the filter's.
    np.testing.assert_array_equal(f.covariance, want["covariance"][-1])
    np.testing.assert_allclose(np.sqrt(np.diag(f.covariance)), want["std"][-1], rtol=1e-15)


def short_slice(d, a, b):
    return {k: v[a:b] for k, v in d.items()}


def test_status_arrays_describe_the_steps(part):
    res = triaid.run("eskf", *args(part))
    # Every accepted sample of the ESKF propagates with the gyro once initialised.
    init = res["initialised"] & res["accepted"]
    gyro = res["outcome_gyro"][init]
    assert set(np.unique(gyro)) <= {0, 1}
    assert np.count_nonzero(gyro == 1) > 0.9 * np.count_nonzero(init)
    # The heading innovations are gathered over 0.1 s and fused once per period: about
    # 10 Hz of the trial's 285.7 Hz.
    stale = triaid.OUTCOMES.index("stale")
    duration = part["t"][-1] - part["t"][0]
    heading = np.count_nonzero(res["outcome_heading"] != 0)
    assert 0.5 * duration / 0.1 < heading < 2 * duration / 0.1
    # The counts agree with the outcomes.
    codes = np.stack([res[f"outcome_{k}"] for k in triaid.FUSIONS])
    np.testing.assert_array_equal(res["fused"], np.sum(codes == 1, axis=0))
    rejected = (codes >= 2) & (codes != stale)
    np.testing.assert_array_equal(res["rejected"], np.sum(rejected, axis=0))
    # A sample refused as a whole has an error code and no outcome.
    refused = ~res["accepted"]
    assert np.all(res["error"][refused] > 0) and np.all(res["error"][~refused] == 0)
    assert np.all(codes[:, refused] == 0)


def test_the_online_hard_iron_estimate_has_its_outcomes(part):
    # Off by default: its array is all "not tried".
    assert "hard_iron" in triaid.FUSIONS
    assert np.all(triaid.run("eskf", *args(part))["outcome_hard_iron"] == 0)
    # Switched on (its defaults), the values that enter it are in its array, and the counts
    # still agree with the outcomes of every kind.
    res = triaid.run("eskf", *args(part), hard_iron=True)
    assert np.count_nonzero(res["outcome_hard_iron"] == 1) > 0
    codes = np.stack([res[f"outcome_{k}"] for k in triaid.FUSIONS])
    np.testing.assert_array_equal(res["fused"], np.sum(codes == 1, axis=0))
    stale = triaid.OUTCOMES.index("stale")
    np.testing.assert_array_equal(res["rejected"], np.sum((codes >= 2) & (codes != stale), axis=0))
    # The status of a single step names it with the same key.
    f = triaid.Filter("eskf", {"hard_iron": True})
    seen = set()
    for k in range(N):
        m = part["mag"][k]
        f.update(part["t"][k], part["gyr"][k], part["acc"][k], None if np.isnan(m[0]) else m)
        seen |= set(f.status["outcomes"])
    assert "hard_iron" in seen and seen <= set(triaid.FUSIONS)
    # Its estimate: as many values as were fused into it, a finite offset with a positive
    # std, a field norm near the trial's (the magnetometer norm's median, within a tenth).
    h = f.hard_iron
    assert h is not None and set(h) == {"offset", "std", "field_norm", "applied", "values"}
    fused = np.count_nonzero(res["outcome_hard_iron"] == 1)
    assert h["values"] == fused
    assert h["offset"].shape == (3,) and np.all(np.isfinite(h["offset"]))
    assert np.all(h["std"] > 0)
    m = part["mag"][: N][~np.isnan(part["mag"][: N, 0])]
    assert abs(h["field_norm"] / np.median(np.linalg.norm(m, axis=1)) - 1) < 0.1
    assert triaid.Filter("eskf").hard_iron is None


def test_the_carried_field_estimate_on_the_undisturbed_trial(trial):
    # On in every gyro-propagated ESKF variant; the undisturbed trial carries no field: the
    # whole trial never opens it, and what it holds stays under the 5 % of the field norm
    # below which it is not subtracted.
    f = triaid.Filter("eskf")
    for k in range(len(trial["t"])):
        m = trial["mag"][k]
        f.update(trial["t"][k], trial["gyr"][k], trial["acc"][k], None if np.isnan(m[0]) else m)
    c = f.carried_field
    assert c is not None and set(c) == {"field", "std", "applied", "rescue_only", "openings"}
    assert c["field"].shape == (3,) and c["std"].shape == (3,) and np.all(c["std"] > 0)
    assert c["openings"] == 0 and not c["applied"] and not c["rescue_only"]
    m = trial["mag"][~np.isnan(trial["mag"][:, 0])]
    assert np.linalg.norm(c["field"]) < 0.05 * np.median(np.linalg.norm(m, axis=1))
    # Not tracked without gyro propagation, nor by the baselines.
    assert triaid.Filter("eskf-triaid").carried_field is None
    assert triaid.Filter("madgwick").carried_field is None


def test_the_gyro_drift_test_finds_nothing_on_the_undisturbed_trial(trial):
    # On in every gyro-propagated ESKF variant with a magnetometer; the unfaulted trial's gyro
    # keeps its bias, so the test never fires (as on all 15 public BROAD trials).
    f = triaid.Filter("eskf")
    for k in range(len(trial["t"])):
        m = trial["mag"][k]
        f.update(trial["t"][k], trial["gyr"][k], trial["acc"][k], None if np.isnan(m[0]) else m)
    assert f.gyro_drift_detections == 0
    # Not without gyro propagation, nor in the baselines.
    assert triaid.Filter("eskf-triaid").gyro_drift_detections is None
    assert triaid.Filter("madgwick").gyro_drift_detections is None


def test_magnetometer_nan_rows_are_not_fresh(part):
    # Rows of NaN mean "no fresh value": the same as passing None for that sample.
    f = triaid.Filter("eskf")
    for k in range(N):
        m = part["mag"][k]
        f.update(part["t"][k], part["gyr"][k], part["acc"][k], None if np.isnan(m[0]) else m)
    want = triaid.run("eskf", *args(part))
    np.testing.assert_array_equal(f.nav_from_body, want["quat"][-1])
    # A filter that holds the last fresh value (`triad`) uses it on the rows in between:
    # its estimate is TRIAD of the accelerometer with the last fresh magnetometer value.
    res = triaid.run("triad", *args(part))
    last = part["mag"].copy()
    for k in range(1, N):
        if np.isnan(last[k, 0]):
            last[k] = last[k - 1]
    est, _ = triaid.triad(part["acc"], last, degenerate="skip")
    ok = np.isfinite(est[:, 0]) & res["initialised"] & (res["outcome_attitude"] == 1)
    assert np.count_nonzero(ok) > 0.9 * N
    d = np.abs(np.sum(est[ok] * res["quat"][ok], axis=1))
    assert np.min(d) > 1 - 1e-12
    # Without a magnetometer at all, `eskf` starts 6-axis (tilt from the accelerometer, its
    # heading unobservable) once no magnetometer value has come for its `mag_wait` (1 s),
    # and `eskf-6d` from the first sample; a filter that needs TRIAD frames cannot start.
    res = triaid.run("eskf", part["t"], part["gyr"], part["acc"])
    waited = part["t"][~res["initialised"]] - part["t"][0]
    assert res["initialised"][-1] and waited.max() <= 1.0
    assert triaid.run("eskf-6d", part["t"], part["gyr"], part["acc"])["initialised"].all()
    res = triaid.run("eskf-gyro-triaid", part["t"], part["gyr"], part["acc"])
    assert not res["initialised"].any()
    assert set(res["error"]) == {triaid.SAMPLE_ERRORS.index("not-initialised")}


def bad_inputs(part):
    """(description, arrays, expected message) for every kind of bad input."""
    n = 10
    base = {k: np.array(part[k][:n], dtype=float) for k in ("t", "gyr", "acc", "mag")}
    base["mag"] = np.tile([15.0, 20.0, -40.0], (n, 1))  # µT, every row fresh ...
    base["mag"][1::2] = np.nan  # ... but the odd ones, which are not: fine

    def with_(key, row, col, value):
        d = {k: v.copy() for k, v in base.items()}
        if d[key].ndim == 1:
            d[key][row] = value
        else:
            d[key][row, col] = value
        return d

    t = base["t"]
    cases = [
        ("NaN time", with_("t", 7, None, np.nan), r"t\[7\]: time at t = NaN s is not finite"),
        ("NaN gyr", with_("gyr", 5, 1, np.nan), rf"gyr\[5\]: gyroscope at t = {rs(t[5])} s is not finite"),
        ("inf gyr", with_("gyr", 1, 0, np.inf), rf"gyr\[1\]: gyroscope at t = {rs(t[1])} s is not finite"),
        ("NaN acc", with_("acc", 3, 2, np.nan), rf"acc\[3\]: accelerometer at t = {rs(t[3])} s is not finite"),
        ("partly NaN mag", with_("mag", 4, 0, np.nan), rf"mag\[4\]: magnetometer at t = {rs(t[4])} s is not finite \(a row of three NaN"),
        ("inf mag", with_("mag", 2, 2, -np.inf), rf"mag\[2\]: magnetometer at t = {rs(t[2])} s is not finite$"),
        ("time going back", with_("t", 6, None, t[2]), rf"t\[6\]: time did not increase: t = {rs(t[2])} s after {rs(t[5])} s"),
        ("repeated time", with_("t", 6, None, t[5]), r"t\[6\]: time did not increase"),
    ]
    shapes = [
        ("gyr (N, 4)", dict(base, gyr=np.zeros((n, 4))), r"gyr: expected shape \(N, 3\), got \(10, 4\)"),
        ("acc 1-D", dict(base, acc=np.zeros(3 * n)), r"acc: expected shape \(N, 3\), got \(30,\)"),
        ("t 2-D", dict(base, t=base["t"][:, None]), r"t: expected shape \(N,\), got \(10, 1\)"),
        ("mag rows", dict(base, mag=base["mag"][:-1]), r"mag: has 9 rows, `t` has 10"),
        ("gyr rows", dict(base, gyr=base["gyr"][:3]), r"gyr: has 3 rows, `t` has 10"),
        ("not numbers", dict(base, acc=[["a", "b", "c"]] * n), r"acc: not an array of numbers"),
    ]
    return base, cases + shapes


def test_bad_input_raises_value_error_naming_array_row_and_time(part):
    base, cases = bad_inputs(part)
    for what, d, pattern in cases:
        with pytest.raises(ValueError, match=pattern):
            triaid.run("eskf", *args(d))
        with pytest.raises(ValueError, match=pattern):
            triaid.Filter("madgwick").update_batch(*args(d))


def test_a_failed_call_leaves_the_filter_as_it_was(part):
    base, cases = bad_inputs(part)
    want = triaid.run("eskf", *args(part))
    f = triaid.Filter("eskf")
    f.update_batch(*args(short_slice(part, 0, 1000)))
    before = (f.nav_from_body, f.covariance, f.bias, f.status)
    # Every bad batch, then bad single samples, in the middle of a run.
    for _, d, _ in cases:
        later = {k: (v + part["t"][999] + 1 if k == "t" and isinstance(v, np.ndarray) else v)
                 for k, v in d.items()}
        with pytest.raises(ValueError):
            f.update_batch(*args(later))
    t, g, a, m = (part[k][1000] for k in ("t", "gyr", "acc", "mag"))
    for bad, pattern in [
        (dict(t=np.nan), r"^t: time at t = NaN s is not finite"),
        (dict(t=part["t"][999]), r"^t: time did not increase"),
        (dict(gyr=[np.nan, 0, 0]), rf"^gyr: gyroscope at t = {rs(t)} s is not finite"),
        (dict(acc=[0, 0, np.inf]), rf"^acc: accelerometer at t = {rs(t)} s is not finite"),
        (dict(mag=[1.0, np.nan, 2.0]), rf"^mag: magnetometer at t = {rs(t)} s"),
        (dict(gyr=[0, 0]), r"gyr: expected shape \(3,\), got \(2,\)"),
        (dict(mag=np.zeros((1, 3))), r"mag: expected shape \(3,\), got \(1, 3\)"),
    ]:
        kw = dict(dict(t=t, gyr=g, acc=a, mag=m), **bad)
        with pytest.raises(ValueError, match=pattern):
            f.update(**kw)
    after = (f.nav_from_body, f.covariance, f.bias, f.status)
    for x, y in zip(before[:3], after[:3]):
        np.testing.assert_array_equal(x, y)
    same_status(before[3], after[3])
    # ... and goes on exactly as if nothing had happened.
    rest = f.update_batch(*args(short_slice(part, 1000, N)))
    np.testing.assert_array_equal(rest["quat"], want["quat"][1000:])
    np.testing.assert_array_equal(rest["bias"], want["bias"][1000:])


def test_unknown_filters_and_bad_configs_raise_value_error(part):
    with pytest.raises(ValueError, match=r"unknown filter `nope` \(known: gyro, triad"):
        triaid.Filter("nope")
    with pytest.raises(ValueError, match=r"unknown filter `nope`"):
        triaid.run("nope", *args(part))
    with pytest.raises(ValueError, match=r"unknown filter `nope`"):
        triaid.Filter("nope", {"beta": 0.1})
    with pytest.raises(ValueError, match=r"<config>: unknown field `betta`"):
        triaid.Filter("madgwick", {"betta": 0.1})
    with pytest.raises(ValueError, match=r"<config>: line 2: unknown field `betta`"):
        triaid.Filter("madgwick", "beta = 0.1\nbetta = 0.1\n")
    with pytest.raises(ValueError, match=r"<options>: unknown field `betta`"):
        triaid.Filter("madgwick", betta=0.1)
    with pytest.raises(ValueError, match=r"unknown field `mag_noise`"):
        triaid.Filter("eskf", heading={"mag_noise": 1.0})
    with pytest.raises(ValueError, match=r"<config>: invalid configuration: beta"):
        triaid.Filter("madgwick", {"beta": -1.0})
    with pytest.raises(ValueError, match=r"invalid type"):
        triaid.Filter("madgwick", {"beta": "fast"})
    with pytest.raises(ValueError, match=r"config key `init.declination`: None"):
        triaid.Filter("madgwick", {"init": {"declination": None}})
    with pytest.raises(ValueError, match=r"<config>: "):
        triaid.Filter("madgwick", "beta = = 1")
    with pytest.raises(TypeError, match=r"config: expected a dict or TOML text"):
        triaid.Filter("madgwick", 0.1)
    # Nested keys reach the nested configuration, with numpy scalars as values.
    a = triaid.run("eskf", *args(part), heading={"mag_noise_relative": np.float32(3.0)})
    b = triaid.run("eskf", *args(part), config="[heading]\nmag_noise_relative = 3.0\n")
    np.testing.assert_array_equal(a["quat"], b["quat"])
    assert np.nanmax(np.abs(a["quat"] - triaid.run("eskf", *args(part))["quat"])) > 0


def test_strict_mode_raises_on_a_refused_sample_and_undoes_the_batch(part):
    # Without a fresh magnetometer value in its first rows, the ESKF cannot start.
    d = {k: v.copy() for k, v in part.items()}
    d["mag"][:5] = np.nan
    refused = triaid.run("eskf", *args(d))
    assert not refused["accepted"][0]
    assert triaid.SAMPLE_ERRORS[refused["error"][0]] == "not-initialised"
    f = triaid.Filter("eskf", strict=True)
    with pytest.raises(ValueError, match=rf"sample\[0\]: not initialised"):
        f.update_batch(*args(d))
    assert f.nav_from_body is None and f.status["t"] is None
    # A refusal in the middle undoes the whole batch.
    f.update_batch(*args(short_slice(part, 0, 500)))
    q = f.nav_from_body
    e = short_slice(part, 500, 600)
    e = {k: v.copy() for k, v in e.items()}
    e["t"][50:] += 5.0  # a 5 s gap: longer than the ESKF's max_dt
    with pytest.raises(ValueError, match=r"t\[50\]: time jumped by"):
        f.update_batch(*args(e))
    np.testing.assert_array_equal(f.nav_from_body, q)
    # Not strict: the refused sample is recorded and the filter goes on.
    g = triaid.Filter("eskf")
    g.update_batch(*args(short_slice(part, 0, 500)))
    out = g.update_batch(*args(e))
    assert not out["accepted"][50] and out["accepted"][49]
    assert triaid.SAMPLE_ERRORS[out["error"][50]] == "time-jump"
    assert g.status["accepted"] is not None


def test_single_update_reports_refusals_in_its_status(part):
    f = triaid.Filter("eskf")
    assert f.update(0.0, [0, 0, 0], [0, 0, 9.81], None) is False
    s = f.status
    assert s["accepted"] is False and s["error"] == "not-initialised"
    assert "not initialised" in s["message"]
    assert f.update(0.01, (0, 0, 0), np.array([0, 0, 9.81]), [0, 20, -40]) is True
    s = f.status
    assert s["accepted"] and s["error"] is None and s["initialised"]
    assert f.nav_from_body is not None and f.bias is not None
    assert set(s["outcomes"]) <= set(triaid.FUSIONS)
    for o in s["outcomes"].values():
        assert o["outcome"] in triaid.OUTCOMES
        if o["outcome"] == "fused":
            assert len(o["innovation"]) == 3 and len(o["innovation_variance"]) == 3
    f.reset()
    assert f.nav_from_body is None and f.status["t"] is None


def test_batches_release_the_gil(trial):
    # A Python thread makes progress while a batch runs in another thread.
    window = {}

    def work():
        window["start"] = time.perf_counter()
        for _ in range(3):
            triaid.run("eskf-triaid", *args(trial))
        window["end"] = time.perf_counter()

    ticks = []
    worker = threading.Thread(target=work)
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
    worker.join()
    inside = [x for x in ticks if window["start"] < x < window["end"]]
    # With the GIL held for the whole batch, only the few ticks around the thread switches
    # would fall inside; released, the loop spins through the whole call.
    assert len(inside) > 1000, (len(inside), window["end"] - window["start"])


def test_a_nan_gyro_row_is_a_sample_without_a_gyro_value(part):
    """A row of three NaN in `gyr` is no gyro value, not bad input: the ESKF bridges it (every
    sample accepted, the row's gyro propagation rejected), Madgwick refuses it with the
    `missing-gyro` error and takes the next sample; a partly NaN row still raises."""
    d = {k: np.array(v[:1000], dtype=float) for k, v in part.items()}
    d["gyr"][600:610] = np.nan
    eskf = triaid.run("eskf", *args(d))
    assert eskf["accepted"][1:].all()
    assert (eskf["outcome_gyro"][600:610] != triaid.OUTCOMES.index("fused")).all()
    assert (eskf["outcome_gyro"][610:] == triaid.OUTCOMES.index("fused")).all()
    mad = triaid.run("madgwick", *args(d))
    assert not mad["accepted"][600:610].any()
    assert {triaid.SAMPLE_ERRORS[e] for e in mad["error"][600:610]} == {"missing-gyro"}
    assert mad["accepted"][610:].all()
    d["gyr"][700, 1] = np.inf
    d["gyr"][700, 0] = np.nan
    with pytest.raises(ValueError, match=r"gyr\[700\]: gyroscope at t = .* is not finite \(a row of three NaN"):
        triaid.run("eskf", *args(d))
