"""triaid: attitude and heading estimation (AHRS) over numpy arrays.

Units and frames: t in s, gyr in rad/s, acc in m/s² (specific force, up at rest), mag in µT,
all in the body frame; a row of NaN in ``mag`` = no fresh magnetometer value. Quaternions are
``nav_from_body`` Hamilton ``w, x, y, z`` in ENU (x east, y magnetic north, z up);
covariances are those of the body-frame attitude error ``q_true = q_est * Exp(delta)``, rad².
"""

import os
from typing import Any, Dict, List, Literal, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

#: Every filter variant name accepted by ``Filter`` and ``run``.
VARIANTS: Tuple[str, ...]
#: The sensors the ESKF variants can be set for (``sensor=``): "broad" (the defaults, the
#: BROAD IMU's figures) and "ah100b" (the AH100B's gyro bias prior, rate error and delay).
SENSORS: Tuple[str, ...]
#: The fusion kinds, suffixes of the ``outcome_*`` arrays: gyro, triaid, gravity, heading,
#: attitude, zero_rate, hard_iron (the ESKF's online hard-iron estimate, with ``hard_iron``).
FUSIONS: Tuple[str, ...]
#: Names of the outcome codes of the ``outcome_*`` arrays: 0 "none" (not tried), 1 "fused",
#: then the rejection reasons ("innovation-gate", "acceleration-norm", ..., "stale", "other").
OUTCOMES: Tuple[str, ...]
#: Names of the codes of the ``error`` array (0: "", the sample was accepted).
SAMPLE_ERRORS: Tuple[str, ...]

ArrayLike = npt.ArrayLike
FloatArray = npt.NDArray[np.float64]
Config = Union[Mapping[str, Any], str, None]
Anchor = Literal["accelerometer", "magnetometer"]

class Filter:
    """An attitude filter of any variant (``VARIANTS``), fed one sample or a batch at a time.

    ``config``: a dict or TOML text of the variant's configuration keys (SI units: s, rad,
    rad/s, m/s², µT), laid over its defaults as ``triaid run --config FILE.toml`` does;
    ``**options``: more keys, laid over ``config``. Unknown keys or out-of-range values raise
    ``ValueError`` naming the key. ``sensor`` (``SENSORS``): the sensor the ESKF variants are
    set for, under ``config``, as ``triaid run --sensor`` (other variants are unchanged).

    Bad input (non-finite values, a partly NaN ``mag`` row, time not increasing, wrong
    shapes) raises ``ValueError`` naming the array, row and time, and feeds nothing. A
    well-formed sample that the filter refuses (no magnetometer value to start from, a step
    longer than its ``max_dt``, nearly parallel vectors) is recorded (``accepted`` false,
    ``error``) and leaves the filter as it was; with ``strict=True`` it raises ``ValueError``
    and a batch is undone as a whole.
    """

    def __init__(
        self,
        filter: str,
        config: Config = None,
        *,
        strict: bool = False,
        sensor: str = "broad",
        **options: Any,
    ) -> None: ...
    def update(
        self, t: float, gyr: ArrayLike, acc: ArrayLike, mag: Optional[ArrayLike] = None
    ) -> bool:
        """Feeds one sample: ``t`` s, ``gyr`` (3,) rad/s, ``acc`` (3,) m/s², ``mag`` (3,) µT
        or None/NaN when not fresh. Returns whether the filter accepted it (see ``status``)."""
    def update_batch(
        self,
        t: ArrayLike,
        gyr: ArrayLike,
        acc: ArrayLike,
        mag: Optional[ArrayLike] = None,
        *,
        full_covariance: bool = False,
    ) -> Dict[str, np.ndarray]:
        """Feeds N samples without holding the GIL; returns the same arrays as ``run``."""
    @property
    def nav_from_body(self) -> Optional[FloatArray]:
        """(4,) ``w, x, y, z``, ENU; None before initialisation."""
    @property
    def covariance(self) -> Optional[FloatArray]:
        """(3, 3) body-frame attitude error covariance, rad²; None where the filter has none."""
    @property
    def bias(self) -> Optional[FloatArray]:
        """(3,) gyro bias, rad/s, body frame; None where the filter has none."""
    @property
    def hard_iron(self) -> Optional[Dict[str, Any]]:
        """The online hard-iron estimate (ESKF with ``hard_iron`` on): ``offset`` and ``std``
        (3,) in the magnetometer's unit, ``field_norm``, ``applied``, ``values``; None when
        off or before a value entered it."""
    @property
    def carried_field(self) -> Optional[Dict[str, Any]]:
        """The field riding with the sensor as the ESKF's carried-field tracker has it (every
        gyro-propagated ESKF variant): ``field`` and ``std`` (3,) in the magnetometer's unit,
        body frame, ``applied``, ``rescue_only``, ``openings``; None when off or before a
        value entered it."""
    @property
    def gyro_drift_detections(self) -> Optional[int]:
        """How many times the ESKF's gyro drift test found the bias about the vertical changed
        in motion (and learnt it again); None where the filter has no such test (a baseline,
        the test off, TRIAID propagation, no magnetometer in use)."""
    @property
    def status(self) -> Dict[str, Any]:
        """The last update: ``t`` (s), ``accepted``, ``error`` (a ``SAMPLE_ERRORS`` name or
        None), ``message``, ``initialised``, ``at_rest``, ``fused``, ``rejected`` (counts;
        "stale" is not a rejection), ``outcomes``: {kind: {"outcome": an ``OUTCOMES`` name,
        "test_ratio": float or None, and when fused "innovation" and "innovation_variance",
        tuples of three}}."""
    @property
    def name(self) -> str: ...
    @property
    def uses_magnetometer(self) -> bool: ...
    def reset(self) -> None:
        """Forgets the state (keeps the configuration)."""

def run(
    filter: str,
    t: ArrayLike,
    gyr: ArrayLike,
    acc: ArrayLike,
    mag: Optional[ArrayLike] = None,
    config: Config = None,
    *,
    strict: bool = False,
    full_covariance: bool = False,
    sensor: str = "broad",
    **options: Any,
) -> Dict[str, np.ndarray]:
    """Runs a fresh ``Filter(filter, config, strict=strict, sensor=sensor, **options)`` over
    N samples.

    ``t`` (N,) s, ``gyr`` (N, 3) rad/s, ``acc`` (N, 3) m/s², ``mag`` (N, 3) µT with rows of
    NaN where not fresh (or None: no magnetometer). Returns, one row per sample:

    - ``quat`` (N, 4): ``nav_from_body`` w, x, y, z (ENU); NaN before initialisation;
    - ``bias`` (N, 3): gyro bias, rad/s; NaN where the filter has none;
    - ``std`` (N, 3): attitude 1-sigma per body axis, rad (as ``triaid run`` writes);
    - ``covariance`` (N, 3, 3), only with ``full_covariance=True``: rad²; NaN where the
      filter has none;
    - ``accepted``, ``initialised``, ``at_rest``: bool;
    - ``error``: int8 codes of ``SAMPLE_ERRORS`` (0: accepted);
    - ``fused``, ``rejected``: uint8 counts of fused and rejected observations or increments;
    - ``outcome_<kind>`` for each kind in ``FUSIONS``: int8 codes of ``OUTCOMES``.
    """

def triad(
    acc: ArrayLike,
    mag: ArrayLike,
    *,
    t: Optional[ArrayLike] = None,
    anchor: Anchor = "accelerometer",
    min_angle: Optional[float] = None,
    accel_noise_std: Optional[float] = None,
    accel_quantisation: Optional[float] = None,
    mag_noise_std: Optional[float] = None,
    mag_quantisation: Optional[float] = None,
    inclination: Optional[float] = None,
    declination: float = 0.0,
    field: Optional[ArrayLike] = None,
    degenerate: Literal["raise", "skip"] = "raise",
) -> Tuple[FloatArray, FloatArray]:
    """TRIAD per row with its covariance: ``(quat (N, 4), covariance (N, 3, 3))``.

    ``acc`` (N, 3) m/s², ``mag`` (N, 3) µT, body frame; NaN rows of ``mag`` give NaN rows.
    Noise: per-axis standard deviations and quantisation steps in sensor units (None: the
    defaults, 0.03 m/s² with 3.9 mg steps and 0.2 µT with 0.227 µT steps; a step of 0: none).
    ``min_angle`` rad (default 5 deg). Reference field: ``field`` (3,) ENU, or
    ``inclination`` (rad, positive down) and ``declination`` (rad, positive east); by default
    the dip measured at the first row with a magnetometer value. ``t`` only names times in
    messages. Degenerate rows (zero or nearly parallel vectors, which real recordings have a
    few of) raise ``ValueError`` naming the row, or with ``degenerate="skip"`` give NaN rows.
    """

def triaid_increments(
    t: ArrayLike,
    acc: ArrayLike,
    mag: ArrayLike,
    *,
    anchor: Anchor = "accelerometer",
    min_angle: Optional[float] = None,
    accel_noise_std: Optional[float] = None,
    accel_quantisation: Optional[float] = None,
    mag_noise_std: Optional[float] = None,
    mag_quantisation: Optional[float] = None,
    extraction: Literal["exact", "paper-small-angle"] = "exact",
    max_dt: Optional[float] = 1.0,
    degenerate: Literal["raise", "skip"] = "raise",
) -> Dict[str, np.ndarray]:
    """TRIAID increments between the TRIAD frames of consecutive rows with a magnetometer
    value (NaN rows are spanned), one row per increment:

    - ``t`` (end, s), ``dt`` (s), ``index`` and ``start_index`` (input rows of its frames);
    - ``dtheta`` (M, 3) rad: body-frame rotation vector, ``q_end = q_start * Exp(dtheta)``;
    - ``covariance`` (M, 3, 3) rad²: ``P_n + dA P_{n-1} dAᵀ`` (eq. 14);
    - ``cross_covariance`` (M, 3, 3) rad²: ``Cov(eps_previous, eps_this) = -P_{n-1} dAᵀ``;
      NaN in the first row.

    ``max_dt``: longest span between two frames, s (None: no limit); longer raises.
    ``degenerate="skip"`` spans rows with zero or nearly parallel vectors instead of raising.
    """

def read_recording(
    path: Union[str, os.PathLike],
    *,
    mag_freshness: Literal["changed-not-interpolated", "changed", "every-row"] = ...,
    columns: Optional[str] = None,
    units: Optional[str] = None,
    axes: Optional[str] = None,
) -> Dict[str, np.ndarray]:
    """A recording CSV (gzipped or not) as arrays: ``t``, ``gyr``, ``acc``, ``mag`` (NaN rows
    where not fresh), and where the file has them ``quat`` (truth, NaN where missing) and
    ``moving`` (bool). ``columns``, ``units``, ``axes``: the texts of ``triaid run
    --columns``, ``--units`` and ``--axes`` (e.g. ``units="gyro=deg/s,accel=g,mag=gauss"``,
    ``axes="mag=y,x,-z"``). ``OSError`` if it cannot be opened; ``ValueError`` naming the
    line and field if malformed, or saying why an option's text is bad."""

def evaluate(
    paths: Union[str, os.PathLike, Sequence[Union[str, os.PathLike]]],
    filters: Union[str, Sequence[str], None] = None,
    *,
    sensor: str = "broad",
    config: Union[str, Dict[str, Any], None] = None,
    inject: Optional[str] = None,
    reverse: bool = False,
    decimate: Optional[int] = None,
    start_before_motion: Optional[float] = None,
    calibration: Union[str, os.PathLike, None] = None,
    columns: Optional[str] = None,
    units: Optional[str] = None,
    axes: Optional[str] = None,
    strict: bool = False,
) -> Dict[str, Any]:
    """The object ``triaid eval --json`` prints with the same options (``--sensor``,
    ``--config``, ``--inject``, ``--reverse``, ``--decimate``, ``--start-before-motion``,
    ``--calibration``, ``--columns``, ``--units``, ``--axes``, ``--strict``): ``{"results":
    [...], "mean": [...]}`` (and ``"sensor"`` when not "broad"), RMSE in degrees (BROAD's
    metric)."""
