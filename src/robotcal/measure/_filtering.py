r"""Filtering and differentiation of torque logs: what dynamic identification needs from a raw log.

:func:`filter_log` runs, in this order:

1. **Zero-phase low-pass filtering.** A Butterworth filter of order ``order`` and cut-off ``cutoff``
   (Hz), run forwards and backwards (``scipy.signal.sosfiltfilt``: no phase lag, magnitude response
   squared, so the cut-off is where the gain is 1/2, -6 dB), applied *identically* to the positions
   and the torques, so that both see the same delay (none) and the same attenuation.
   The cut-off should sit above the trajectory's highest harmonic and below the noise: for an
   excitation of H harmonics of f Hz, a few times H f (``robotcal excite`` prints H f). It must be
   below the decimated Nyquist frequency (it is the anti-alias filter of step 3).
2. **Central differences.** qd and qdd of the filtered positions by second-order central differences
   (``numpy.gradient``; one-sided at the ends, which step 4 trims away).
3. **Parallel decimation.** Every ``decimate``-th sample of positions, velocities, accelerations and
   torques alike, so that the regressor computed on the decimated states and the torques stay
   paired.
4. **Border trimming.** ``trim`` seconds off both ends (default 3 / cutoff: the filter's start-up and
   run-out transients and the one-sided differences).
5. **Rest trimming** (``rest_velocity``): the leading and trailing samples where every joint moves
   slower than ``rest_velocity`` (rad/s) are dropped: at rest sign(qd) is noise, and a long rest
   only weights the static torques.
6. **Velocity dead-band** (``dead_band``): samples where some joint's |qd| is below ``dead_band``
   (rad/s) are dropped, so that the Coulomb term sign(qd) is never taken from noise (the samples
   left keep their own times; the count dropped is in the meta).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError
from robotcal.measure._torquelog import TorqueLog

SAMPLE_TIME_TOLERANCE = 1e-3
"""A log whose steps differ from their median by more than this fraction is not evenly sampled."""


def sample_time(time: NDArray[np.float64], what: str = "torque log") -> float:
    """The log's sample time, s: the median step, refusing a log that is not evenly sampled."""
    if len(time) < 3:
        raise DataError(f"{what}: {len(time)} samples are too few to filter")
    steps = np.diff(time)
    dt = float(np.median(steps))
    off = np.abs(steps - dt) > SAMPLE_TIME_TOLERANCE * dt
    if off.any():
        k = int(np.flatnonzero(off)[0])
        raise DataError(
            f"{what}: not evenly sampled: the step from row {k} to {k + 1} is {steps[k]:.6g} s, the median "
            f"{dt:.6g} s; read it with a nominal sample time (sample_time=) if its timestamps jitter"
        )
    return dt


def _log_sample_time(log: TorqueLog) -> float:
    """:func:`sample_time` of the log's times, or the reader's nominal one (``sample_time=``) where they agree
    to 1e-9: exact, where the median step of ``k * dt`` rounds."""
    dt = sample_time(log.time)
    nominal = log.meta.get("sample_time_s")
    return float(nominal) if isinstance(nominal, float) and abs(nominal - dt) <= 1e-9 * dt else dt


def _positive(value: float, name: str) -> float:
    v = float(value)
    if not (np.isfinite(v) and v >= 0):
        raise DataError(f"{name}= must be a finite non-negative number, got {value!r}")
    return v


def _lowpass(x: NDArray[np.float64], cutoff: float, fs: float, order: int) -> NDArray[np.float64]:
    from scipy.signal import butter, sosfiltfilt

    sos = butter(order, cutoff, btype="low", fs=fs, output="sos")
    return np.asarray(sosfiltfilt(sos, x, axis=0))


def differentiate(q: NDArray[np.float64], dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """qd and qdd (N, n) of evenly sampled positions q (N, n), step ``dt`` s, by central differences."""
    qd = np.gradient(q, dt, axis=0)
    return qd, np.gradient(qd, dt, axis=0)


def _ends_at_rest(qd: NDArray[np.float64], rest_velocity: float) -> tuple[int, int]:
    """First and one-past-last sample where some joint moves at rest_velocity or faster."""
    moving = np.flatnonzero(np.max(np.abs(qd), axis=1) >= rest_velocity)
    if not moving.size:
        raise DataError(f"torque log: no joint moves faster than rest_velocity= {rest_velocity:g} rad/s")
    return int(moving[0]), int(moving[-1]) + 1


def _check_filter(n: int, fs: float, cutoff: float, order: int, decimate: int, trim: float | None) -> float:
    """The settings checked against the log (n samples at fs Hz); returns the trim, s."""
    if int(decimate) < 1 or int(order) < 1:
        raise DataError(f"decimate= and order= must be positive integers, got {decimate!r}, {order!r}")
    cutoff = _positive(cutoff, "cutoff")
    nyquist = fs / (2.0 * int(decimate))
    if not 0 < cutoff < nyquist:
        raise DataError(
            f"cutoff= {cutoff:g} Hz must be above 0 and below the Nyquist frequency {nyquist:g} Hz "
            f"of the log sampled at {fs:g} Hz, decimated by {decimate}"
        )
    if 3 * 2 * int(order) >= n:
        raise DataError(f"torque log: {n} samples are too few for a filter of order {order}")
    return 3.0 / cutoff if trim is None else _positive(trim, "trim")


def filter_log(
    log: TorqueLog,
    *,
    cutoff: float,
    order: int = 4,
    decimate: int = 1,
    trim: float | None = None,
    rest_velocity: float | None = None,
    dead_band: float = 0.0,
) -> TorqueLog:
    """The log filtered, differentiated, decimated and trimmed (see the module for each step).

    Parameters
    ----------
    log : TorqueLog
        Evenly sampled (its own ``qd``/``qdd``, if any, are replaced).
    cutoff : float
        Butterworth cut-off, Hz, below the decimated Nyquist frequency ``fs / (2 decimate)``.
    order, decimate : int
        Filter order (applied twice, forwards and backwards); keep every ``decimate``-th sample.
    trim : float, optional
        s cut from each end; default 3 / cutoff.
    rest_velocity : float, optional
        rad/s; trims the rest at both ends. None keeps it.
    dead_band : float
        rad/s; drops samples where some joint is slower (0: none).

    Returns
    -------
    TorqueLog
        With ``qd`` and ``qdd``; its meta's ``filter`` entry states every setting and the samples kept.

    Raises
    ------
    DataError
        For an uneven log, a cut-off at or above the (decimated) Nyquist frequency, or too few samples left.
    """
    dt = _log_sample_time(log)
    fs = 1.0 / dt
    trim = _check_filter(len(log), fs, cutoff, order, decimate, trim)
    dead_band = _positive(dead_band, "dead_band")
    cols = [j for j, name in enumerate(log.joint_names) if name not in log.excluded]
    q = _lowpass(log.q, cutoff, fs, int(order))
    tau = np.full(log.tau.shape, np.nan)
    tau[:, cols] = _lowpass(log.tau[:, cols], cutoff, fs, int(order))
    qd, qdd = differentiate(q, dt)
    keep = np.arange(0, len(log), int(decimate))
    keep = keep[(log.time[keep] >= log.time[0] + trim) & (log.time[keep] <= log.time[-1] - trim)]
    info: dict[str, Any] = {
        "type": "butterworth zero-phase (sosfiltfilt), central differences",
        **{"cutoff_hz": float(cutoff), "order": int(order), "sample_time_s": dt, "decimate": int(decimate)},
        **{"trim_s": trim, "samples_in": len(log)},
    }
    keep = _trim_slow(keep, qd, rest_velocity, dead_band, info)
    if len(keep) < 2:
        raise DataError(f"torque log: {len(keep)} samples left after trimming and the dead-band (of {len(log)})")
    info["samples_out"] = int(len(keep))
    out = TorqueLog(log.time, q, tau, log.joint_names, qd=qd, qdd=qdd, excluded=log.excluded, meta=log.meta)
    return out.take(keep, filter=info)


def _trim_slow(keep, qd, rest_velocity, dead_band, info):
    """The samples ``keep`` less the rests at both ends and those inside the dead-band; ``info`` says how many."""
    if rest_velocity is not None:
        a, b = _ends_at_rest(qd[keep], _positive(rest_velocity, "rest_velocity"))
        info["rest_trimmed"] = int(len(keep) - (b - a))
        info["rest_velocity"] = float(rest_velocity)
        keep = keep[a:b]
    if dead_band > 0:
        slow = np.min(np.abs(qd[keep]), axis=1) < dead_band
        info["dead_band"], info["dead_band_dropped"] = dead_band, int(slow.sum())
        keep = keep[~slow]
    return keep
