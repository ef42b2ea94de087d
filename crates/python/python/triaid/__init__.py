"""triaid: attitude and heading estimation (AHRS) over numpy arrays.

A thin layer over the Rust crates of the triaid workspace: every filter variant
(``Filter``, ``run``), TRIAD and TRIAID with their covariances (``triad``,
``triaid_increments``), the recording reader (``read_recording``) and BROAD's evaluation
(``evaluate``, the same results as ``triaid eval --json``).

Units and frames, everywhere: time in s, angular rate in rad/s, specific force in m/s²
(pointing up at rest), magnetic field in µT (only its direction and its norm relative to the
reference are used), all in the body frame; a row of NaN in ``mag`` marks a sample without a
fresh magnetometer value. Orientations are Hamilton quaternions ``nav_from_body`` as
``w, x, y, z`` (``v_nav = q * v_body``), navigation frame ENU (x east, y magnetic north,
z up). Covariances are those of the body-frame attitude error ``q_true = q_est * Exp(delta)``,
in rad². Bad input raises ``ValueError`` naming the array, the row and the time.
"""

import json as _json
import os as _os

from ._triaid import (
    FUSIONS,
    OUTCOMES,
    SAMPLE_ERRORS,
    SENSORS,
    VARIANTS,
    Filter,
    __version__,
    read_recording,
    run,
    triad,
    triaid_increments,
)
from ._triaid import evaluate_json as _evaluate_json

__all__ = [
    "FUSIONS",
    "OUTCOMES",
    "SAMPLE_ERRORS",
    "SENSORS",
    "VARIANTS",
    "Filter",
    "__version__",
    "evaluate",
    "read_recording",
    "run",
    "triad",
    "triaid_increments",
]


def evaluate(
    paths,
    filters=None,
    *,
    sensor="broad",
    config=None,
    inject=None,
    reverse=False,
    decimate=None,
    start_before_motion=None,
    calibration=None,
    columns=None,
    units=None,
    axes=None,
    strict=False,
):
    """BROAD's metric for filters on recordings: the object ``triaid eval --json`` prints.

    ``paths``: a recording (``.csv``, ``.csv.gz``) or a folder of them, or a list of such.
    ``filters``: variant names (a list, or a comma-separated string); None for every variant.
    Returns ``{"results": [{"file", "filter", "total_rmse_deg", "heading_rmse_deg",
    "inclination_rmse_deg", "consistency", "samples", "rejected", "ns_per_sample", "gyro"},
    ...], "mean": [{"filter", "total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg",
    "consistency", "gyro"}, ...]}``: RMSE in degrees over the ``moving`` rows with finite truth
    (heading and total None for filters without a magnetometer), the mean over files with
    equal weight; ``consistency`` the mean of squared error over the reported variance,
    heading and inclination (1 = honest), None for filters without a covariance; ``gyro`` the
    gyro faults the filter found (``frozen``, ``saturated``, ``missing`` samples,
    ``episodes``, ``faulted_s``, ``longest_s``, ``drift_detections``: None without the drift
    test), summed over files in a mean. Files run in parallel, without the GIL. Results on BROAD files must credit the dataset (CC BY 4.0, see the README).
    ``sensor`` (``SENSORS``): the sensor the ESKF variants are set for, as ``triaid eval
    --sensor``; when not "broad" the object says it under ``"sensor"``.
    The other keywords are ``triaid eval``'s options, with the same meaning and order of
    application: ``config`` (a dict or TOML text laid over every filter's defaults,
    ``--config``; the peers take none), ``reverse`` (each recording played backwards, the
    ESKF variants told that the sensor's lags are leads, under ``config``), ``decimate``
    (one row of every N), ``start_before_motion`` (s before the first ``moving`` row),
    ``inject`` (a gyro fault model such as ``"freeze:10:1"``), ``calibration`` (a file of
    ``triaid calibrate``), and how the files are read: ``columns``, ``units``, ``axes`` (the
    texts of ``--columns``, ``--units``, ``--axes``) and ``strict`` (a bad row raises
    instead of being skipped and counted).
    """
    if isinstance(paths, (str, bytes, _os.PathLike)):
        paths = [paths]
    paths = [_os.fsdecode(p) for p in paths]
    if isinstance(filters, str):
        filters = [f.strip() for f in filters.split(",") if f.strip()]
    elif filters is not None:
        filters = [str(f) for f in filters]
    if calibration is not None:
        calibration = _os.fsdecode(calibration)
    text = _evaluate_json(
        paths,
        filters,
        sensor,
        config=config,
        inject=inject,
        reverse=reverse,
        decimate=decimate,
        start_before_motion=start_before_motion,
        calibration=calibration,
        columns=columns,
        units=units,
        axes=axes,
        strict=strict,
    )
    return _json.loads(text)
