"""The Python results equal the `triaid` command's on the vendored BROAD trials: the same Rust
code on the same samples, so the differences are those of the CLI's decimal output."""

import json
import re

import numpy as np
import pytest

import triaid

from conftest import TRIALS

# The CLI prints shortest round-trip decimals, which parse back to the same f64: any
# difference at all would be a different computation. 1e-9 is the contract's bound.
TOL = 1e-9


def cli_run(cli, tmp_path, trial_path, filter, config_text=None, sensor=None):
    out = tmp_path / f"{filter}.csv"
    args = ["run", "--filter", filter, "--input", trial_path, "--out", out]
    if sensor is not None:
        args += ["--sensor", sensor]
    if config_text is not None:
        cfg = tmp_path / "config.toml"
        cfg.write_text(config_text)
        args += ["--config", cfg]
    done = cli(*args)
    header = out.read_text().split("\n", 1)[0].split(",")
    table = np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2)
    return dict(zip(header, table.T)), done.stderr


def assert_same_as_cli(res, trial, cols):
    # The CLI writes a row only once the filter has an estimate.
    rows = np.flatnonzero(res["initialised"])
    assert len(rows) == len(cols["t"])
    np.testing.assert_array_equal(trial["t"][rows], cols["t"])
    q = np.stack([cols[k] for k in ("qw", "qx", "qy", "qz")], axis=1)
    assert np.max(np.abs(res["quat"][rows] - q)) <= TOL
    if "bx" in cols:
        b = np.stack([cols[k] for k in ("bx", "by", "bz")], axis=1)
        assert np.max(np.abs(res["bias"][rows] - b)) <= TOL
    else:
        assert np.isnan(res["bias"]).all()
    if "sx" in cols:
        s = np.stack([cols[k] for k in ("sx", "sy", "sz")], axis=1)
        assert np.max(np.abs(res["std"][rows] - s)) <= TOL
    else:
        assert np.isnan(res["std"]).all()
    # Before initialisation there is no estimate.
    assert np.isnan(res["quat"][~res["initialised"]]).all()


def summary_counts(stderr, filter):
    m = re.search(rf"{filter}: read (\d+) samples, fused (\d+), rejected (\d+)", stderr)
    assert m, stderr
    return tuple(int(x) for x in m.groups())


def test_run_equals_the_cli_on_a_broad_trial(cli, tmp_path, trial_path, trial):
    res = triaid.run("eskf", trial["t"], trial["gyr"], trial["acc"], trial["mag"])
    cols, stderr = cli_run(cli, tmp_path, trial_path, "eskf")
    assert {"bx", "sx"} <= set(cols)
    assert_same_as_cli(res, trial, cols)
    # The per-sample status adds up to the CLI's summary (a sample is rejected when the
    # filter refused it or rejected one of its observations for a reason other than stale).
    n, fused, rejected = summary_counts(stderr, "eskf")
    assert n == len(trial["t"])
    assert fused == np.count_nonzero(res["fused"] > 0)
    assert rejected == np.count_nonzero(~res["accepted"] | (res["rejected"] > 0))
    assert rejected > 0, "the trial has rejections, so the counts are exercised"


@pytest.mark.parametrize("filter", ["madgwick", "triad", "gyro"])
def test_baselines_equal_the_cli(cli, tmp_path, trial_path, trial, filter):
    res = triaid.run(filter, trial["t"], trial["gyr"], trial["acc"], trial["mag"])
    cols, stderr = cli_run(cli, tmp_path, trial_path, filter)
    assert_same_as_cli(res, trial, cols)
    n, fused, rejected = summary_counts(stderr, filter)
    assert fused == np.count_nonzero(res["fused"] > 0)
    assert rejected == np.count_nonzero(~res["accepted"] | (res["rejected"] > 0))


def test_a_config_is_laid_over_the_defaults_as_the_cli_does(cli, tmp_path, trial_path, trial):
    text = "beta = 0.1\n[init]\nuse_magnetometer = false\n"
    cols, _ = cli_run(cli, tmp_path, trial_path, "madgwick", text)
    args = (trial["t"], trial["gyr"], trial["acc"], trial["mag"])
    from_text = triaid.run("madgwick", *args, config=text)
    from_dict = triaid.run(
        "madgwick", *args, config={"beta": 0.1, "init": {"use_magnetometer": False}}
    )
    from_options = triaid.run("madgwick", *args, beta=0.1, init={"use_magnetometer": False})
    for res in (from_text, from_dict, from_options):
        assert_same_as_cli(res, trial, cols)
    default = triaid.run("madgwick", *args)
    assert np.nanmax(np.abs(default["quat"] - from_dict["quat"])) > 1e-3


def test_a_sensor_sets_the_eskf_as_the_cli_does(cli, tmp_path, trial_path, trial):
    assert triaid.SENSORS == ("broad", "ah100b")
    args = (trial["t"], trial["gyr"], trial["acc"], trial["mag"])
    text = "[heading]\nmag_noise_relative = 0.03\n"
    cols, _ = cli_run(cli, tmp_path, trial_path, "eskf", text, sensor="ah100b")
    from_text = triaid.run("eskf", *args, config=text, sensor="ah100b")
    from_options = triaid.run(
        "eskf", *args, sensor="ah100b", heading={"mag_noise_relative": 0.03}
    )
    for res in (from_text, from_options):
        assert_same_as_cli(res, trial, cols)
    cols, _ = cli_run(cli, tmp_path, trial_path, "eskf", sensor="ah100b")
    assert_same_as_cli(triaid.Filter("eskf", sensor="ah100b").update_batch(*args), trial, cols)
    # The AH100B's bias prior and rate noise differ from the defaults'.
    default = triaid.run("eskf", *args)
    assert np.nanmax(np.abs(default["quat"] - from_text["quat"])) > 0
    with pytest.raises(ValueError, match=r"unknown sensor `mpu6050` \(known: broad, ah100b\)"):
        triaid.Filter("eskf", sensor="mpu6050")


def test_evaluate_equals_eval_json(cli):
    assert len(TRIALS) == 2, "tests/data holds the two vendored trials"
    filters = ["eskf", "gyro", "madgwick"]
    done = cli("eval", "--filters", ",".join(filters), "--json", *TRIALS)
    want = json.loads(done.stdout)
    got = triaid.evaluate([str(p) for p in TRIALS], filters)
    # The cost per sample is a measurement, not a result.
    for report in (want, got):
        for r in report["results"]:
            assert r.pop("ns_per_sample") > 0
    assert got == want
    # The same with a comma-separated list and a single path.
    one = triaid.evaluate(TRIALS[0], "gyro")
    assert [r["filter"] for r in one["results"]] == ["gyro"]
    del one["results"][0]["ns_per_sample"]
    assert one["results"][0] == next(
        r for r in want["results"] if r["filter"] == "gyro" and r["file"] == str(TRIALS[0])
    )
    # Set for the AH100B, as `eval --sensor ah100b`.
    done = cli("eval", "--filters", "eskf,gyro", "--sensor", "ah100b", "--json", *TRIALS)
    want = json.loads(done.stdout)
    got = triaid.evaluate([str(p) for p in TRIALS], "eskf,gyro", sensor="ah100b")
    for report in (want, got):
        for r in report["results"]:
            assert r.pop("ns_per_sample") > 0
    assert got == want and got["sensor"] == "ah100b"
    with pytest.raises(ValueError, match=r"unknown sensor `x`"):
        triaid.evaluate(TRIALS[0], "eskf", sensor="x")


def eval_json(cli, *args):
    done = cli("eval", "--json", *args, *TRIALS)
    report = json.loads(done.stdout)
    for r in report["results"]:
        assert r.pop("ns_per_sample") > 0
    return report


def evaluate(**options):
    report = triaid.evaluate([str(p) for p in TRIALS], **options)
    for r in report["results"]:
        assert r.pop("ns_per_sample") > 0
    return report


def test_evaluate_takes_the_replay_and_fault_options_of_eval(cli, tmp_path):
    # Each of `eval`'s replay options changes the scores, and Python gives exactly the CLI's.
    plain = evaluate(filters="eskf,gyro")
    cases = [
        (["--reverse"], {"reverse": True}),
        (["--decimate", "3"], {"decimate": 3}),
        (["--start-before-motion", "0.5"], {"start_before_motion": 0.5}),
        (["--inject", "freeze:10:1"], {"inject": "freeze:10:1"}),
        (["--reverse", "--decimate", "3", "--inject", "drop:10:1"],
         {"reverse": True, "decimate": 3, "inject": "drop:10:1"}),
    ]
    for args, options in cases:
        want = eval_json(cli, "--filters", "eskf,gyro", *args)
        got = evaluate(filters="eskf,gyro", **options)
        assert got == want, args
        assert got["mean"] != plain["mean"], args
    # A configuration laid over every filter's defaults, as TOML text or a dict, as `--config`.
    text = "[heading]\nmag_noise_relative = 0.03\n"
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    want = eval_json(cli, "--filters", "eskf", "--reverse", "--config", cfg)
    for config in (text, {"heading": {"mag_noise_relative": 0.03}}):
        assert evaluate(filters="eskf", reverse=True, config=config) == want
    assert want["mean"] != evaluate(filters="eskf", reverse=True)["mean"]


def test_evaluate_refuses_bad_options_saying_which():
    one = [str(TRIALS[0])]
    with pytest.raises(ValueError, match="inject"):
        triaid.evaluate(one, "gyro", inject="melt:1")
    with pytest.raises(ValueError, match="decimate"):
        triaid.evaluate(one, "gyro", decimate=0)
    with pytest.raises(ValueError, match="start_before_motion"):
        triaid.evaluate(one, "gyro", start_before_motion=float("nan"))
    with pytest.raises(ValueError, match="units"):
        triaid.evaluate(one, "gyro", units="gyro=furlongs")
    with pytest.raises(TypeError, match="config: expected a dict or TOML text, got int"):
        triaid.evaluate(one, "eskf", config=3)
    with pytest.raises(ValueError, match="no_such_key"):
        triaid.evaluate(one, "eskf", config={"no_such_key": 1})
    with pytest.raises(OSError):
        triaid.evaluate(one, "eskf", calibration="/nonexistent/cal.toml")
