"""read_recording: a user's own files, with the column names, units and sensor axes the
`triaid` command takes."""

import numpy as np
import pytest

import triaid


def test_read_recording_takes_other_names_units_and_axes(trial, tmp_path):
    """The vendored trial written as another logger might (its own column names, deg/s, g,
    gauss, the magnetometer chip turned as (my, mx, -mz)) reads back as the trial with the
    texts `triaid run` takes; a bad text is a ValueError saying why."""
    n = 3000
    t, gyr, acc, mag = (trial[k][:n] for k in ("t", "gyr", "acc", "mag"))
    turned = np.column_stack([mag[:, 1], mag[:, 0], -mag[:, 2]])
    path = tmp_path / "logger.csv"
    with open(path, "w") as f:
        f.write("Zeit,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,Magn_X,Magn_Y,Magn_Z\n")
        for i in range(n):
            row = [t[i], *np.degrees(gyr[i]), *(acc[i] / 9.80665), *(turned[i] / 100.0)]
            f.write(",".join("" if np.isnan(v) else repr(float(v)) for v in row) + "\n")
    read = triaid.read_recording(
        path,
        mag_freshness="every-row",
        columns="t=Zeit",
        units="gyro=deg/s,accel=g,mag=gauss",
        axes="mag=y,x,-z",
    )
    # Each value went through one conversion each way: a few ulps.
    np.testing.assert_allclose(read["t"], t, rtol=0, atol=0)
    np.testing.assert_allclose(read["gyr"], gyr, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(read["acc"], acc, rtol=1e-14, atol=1e-15)
    fresh = ~np.isnan(mag[:, 0])
    np.testing.assert_allclose(read["mag"][fresh], mag[fresh], rtol=1e-14, atol=1e-13)
    for bad, why in [
        ({"axes": "mag=x,x,z"}, "axis x is named twice"),
        ({"units": "gyro=furlong"}, "unknown unit"),
        ({"columns": "t"}, "columns"),
    ]:
        with pytest.raises(ValueError, match=why):
            triaid.read_recording(path, **bad)
