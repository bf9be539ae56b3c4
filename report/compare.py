"""Achieved against desired, measured where the comparison means something: only over the samples
where the task whose reference is the "desired" value is fully active (after its ramp)."""

from __future__ import annotations

import numpy as np

FULLY_ACTIVE = 0.999
"""A task is fully active when every row of its total activation (internal x transition) is at
least this [-]: before that the solver follows ``A * xdot``, not ``xdot``."""
AGREE_RELATIVE = 0.01
"""Two twists "agree" when they never differ by more than this fraction of the desired one's peak
(as the speed of a point of the object, or each of the linear and the angular parts)."""
AGREE_FLOOR = {"linear": 1e-4, "angular": 1e-4}
"""[m/s], [rad/s]: a gap below this agrees whatever the peak (a twist near zero)."""


def active_mask(log: dict, keys, within: np.ndarray) -> np.ndarray:
    """``within`` and every task of ``keys`` (``A/...`` log keys) fully active (all rows)."""
    mask = np.asarray(within, dtype=bool).copy()
    for key in [keys] if isinstance(keys, str) else keys:
        A = np.asarray(log[key], dtype=float)
        mask &= np.nan_to_num(A.reshape(len(A), -1).min(axis=1), nan=0.0) >= FULLY_ACTIVE
    return mask


def ramp_s(log: dict, within: np.ndarray, active: np.ndarray) -> float | None:
    """Time [s] from the first sample of ``within`` to the first fully active one (``None``: never)."""
    t = log["t"]
    if not within.any() or not active.any():
        return None
    return float(t[active][0] - t[within][0])


def _norms(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.linalg.norm(V[:, :3], axis=1), np.linalg.norm(V[:, 3:], axis=1)


def twist_gap(
    achieved: np.ndarray, desired: np.ndarray, mask: np.ndarray, dt: float, radius_m: float | None = None
) -> dict:
    """Largest ``|achieved - desired|`` over ``mask`` (twists ``[omega; v]``): angular [rad/s],
    linear [m/s]; the desired twist's peaks; whether they agree; the time compared [s]. All ``None``
    when ``mask`` is empty.

    With ``radius_m`` (the object's half length: its grasp points' distance from its origin) the two
    parts are compared as one: the speed of a point of the object, ``|v| + radius_m |omega|`` [m/s],
    so that a near-zero rotation does not turn a gap of 1e-4 rad/s into "100 % of the peak"; they
    agree when the gap's point speed is at most ``AGREE_RELATIVE`` of the desired one's peak (or
    below the linear floor). Without it, each part against its own peak (``AGREE_FLOOR`` each)."""
    keys = ("angular_rad_s", "linear_m_s", "peak_angular_rad_s", "peak_linear_m_s", "relative", "agree")
    if not mask.any():
        return {**dict.fromkeys(keys), "point_speed_m_s": None, "peak_point_speed_m_s": None, "time_s": 0.0}
    gap_w, gap_v = _norms(achieved[mask] - desired[mask])
    peak_w, peak_v = _norms(desired[mask])
    out = {
        "angular_rad_s": float(np.nanmax(gap_w)),
        "linear_m_s": float(np.nanmax(gap_v)),
        "peak_angular_rad_s": float(np.nanmax(peak_w)),
        "peak_linear_m_s": float(np.nanmax(peak_v)),
        "time_s": float(np.sum(mask) * dt),
        "point_speed_m_s": None,
        "peak_point_speed_m_s": None,
    }
    if radius_m is not None:
        gap = float(np.nanmax(gap_v + radius_m * gap_w))
        peak = float(np.nanmax(peak_v + radius_m * peak_w))
        out["point_speed_m_s"], out["peak_point_speed_m_s"] = gap, peak
        out["relative"] = gap / max(peak, AGREE_FLOOR["linear"])
        out["agree"] = bool(gap <= max(AGREE_RELATIVE * peak, AGREE_FLOOR["linear"]))
        return out
    rel_v = out["linear_m_s"] / max(out["peak_linear_m_s"], AGREE_FLOOR["linear"])
    rel_w = out["angular_rad_s"] / max(out["peak_angular_rad_s"], AGREE_FLOOR["angular"])
    out["relative"] = float(max(rel_v, rel_w))
    out["agree"] = bool(
        (out["linear_m_s"] <= max(AGREE_RELATIVE * out["peak_linear_m_s"], AGREE_FLOOR["linear"]))
        and (out["angular_rad_s"] <= max(AGREE_RELATIVE * out["peak_angular_rad_s"], AGREE_FLOOR["angular"]))
    )
    return out
