"""The UVMS altimeter: a downward range sensor sampled at a finite rate and held (the lab's "stairs").

``AltitudeSensor`` casts a ray from the hull bottom ``S`` (``Uvms.hull_bottom_p_V``) along -z_V onto
the analytic ``Terrain`` (exact ``Terrain.ray_intersection``) and reports the altitude, the range
projected on world z: ``altitude_m = range_m * cos(tilt)`` with ``cos(tilt) = z_V . z_W = R_WV[2, 2]``.

Samples at ``t_k = k / rate_hz`` (k = 0, 1, ...: an initialization event gives the sample at the
start, a periodic discrete update the others); outputs are discrete state, so they hold between
samples. A sample's noise and dropout are pure functions of ``(seed, k)``
(``np.random.default_rng([seed, k])``): a run is a function of its scenario.

Outages (``outages_s``, windows ``[t_start_s, t_end_s)``) are scheduled faults: a sample taken in
one is no reading (``outage_mode="none"``: the held value stays) or a NaN reading (``"nan"``).
Output ``age_s`` is how old the last fresh reading is; the controller decides when it is stale.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from diagrams.plants.uvms import Uvms

OUTAGE_MODES = ("none", "nan")


class AltitudeSensor(LeafSystem):
    """Altimeter of the UVMS.

    Input ``q``: plant positions (``uvms.plant.num_positions()``).
    Output ``altitude`` (1) [m]: the held sample. Output ``valid`` (1): 1.0 when the held sample is a
    fresh good reading, 0.0 after a dropout, in an outage or when nothing is in range. Output
    ``age_s`` (1) [s]: time since the last fresh reading (a sample neither dropped nor in an outage).

    A good reading is ``range_m = ideal + noise_std_m * N(0, 1)`` clipped at 0, projected on world
    z. A dropout (probability ``dropout_probability`` per sample) keeps the last value. No return
    within ``max_range_m`` (or the sensor looking up) reads ``max_range_m`` with ``valid = 0``: a lower
    bound of the altitude, the safe side for a minimum-altitude task. Before the first sample the
    state is ``[max_range_m, 0]``.
    """

    def __init__(
        self,
        uvms: Uvms,
        rate_hz: float = 10.0,
        noise_std_m: float = 0.0,
        dropout_probability: float = 0.0,
        seed: int = 0,
        max_range_m: float = 50.0,
        tick_period_s: float | None = None,
        outages_s=(),
        outage_mode: str = "none",
    ) -> None:
        super().__init__()
        if not rate_hz > 0.0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        if not 0.0 <= dropout_probability <= 1.0:
            raise ValueError(f"dropout_probability must be in [0, 1], got {dropout_probability}")
        if noise_std_m < 0.0 or seed < 0 or not max_range_m > 0.0:
            raise ValueError("need noise_std_m >= 0, seed >= 0 and max_range_m > 0")
        if outage_mode not in OUTAGE_MODES:
            raise ValueError(f"outage_mode must be one of {OUTAGE_MODES}, got {outage_mode!r}")
        self.outages_s = tuple((float(a), float(b)) for a, b in outages_s)
        if any(not (0.0 <= a < b) for a, b in self.outages_s):
            raise ValueError(f"outages_s need 0 <= t_start_s < t_end_s, got {self.outages_s}")
        self.outage_mode = outage_mode
        self._uvms = uvms
        self._plant = uvms.plant
        self._plant_context = uvms.plant.CreateDefaultContext()  # this system's own, created once
        self._terrain = uvms.terrain
        self._p_VS = np.array(uvms.hull_bottom_p_V, dtype=float)
        self.rate_hz = float(rate_hz)
        self.period_s = 1.0 / self.rate_hz
        self.noise_std_m = float(noise_std_m)
        self.dropout_probability = float(dropout_probability)
        self.seed = int(seed)
        self.max_range_m = float(max_range_m)

        self.DeclareVectorInputPort("q", uvms.plant.num_positions())
        self._altitude_state = self.DeclareDiscreteState(BasicVector([self.max_range_m]))
        self._valid_state = self.DeclareDiscreteState(BasicVector([0.0]))
        self._index_state = self.DeclareDiscreteState(BasicVector([-1.0]))
        self._fresh_time_state = self.DeclareDiscreteState(BasicVector([0.0]))
        """Time of the last fresh reading [s] (neither a dropout nor in an outage)."""
        self.DeclareStateOutputPort("altitude", self._altitude_state)
        self.DeclareStateOutputPort("valid", self._valid_state)
        self.DeclareVectorOutputPort(
            "age_s",
            1,
            self._calc_age,
            {self.time_ticket(), self.discrete_state_ticket(self._fresh_time_state)},
        )
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        # The initialization event takes the sample at the start; the periodic ones the rest.
        # With ``tick_period_s`` (the control period) the sensor ticks with the loop and samples
        # when a new multiple of 1/rate is reached: its own period accumulates round-off
        # (0.1 + 2 * 0.1 != 0.3) and would land one control step late.
        if tick_period_s is None:
            self.DeclarePeriodicDiscreteUpdateEvent(self.period_s, self.period_s, self._update)
        else:
            if not tick_period_s > 0.0:
                raise ValueError(f"tick_period_s must be > 0, got {tick_period_s}")
            self.DeclarePeriodicDiscreteUpdateEvent(float(tick_period_s), 0.0, self._update)

    # ----- pure functions of the pose and of (seed, k) --------------------------------------------
    def ray(self, plant_q) -> tuple[float, float]:
        """``(range_m, cos_tilt)``: noise-free range along -z_V from the hull bottom, and ``R_WV[2, 2]``.

        ``range_m`` is ``inf`` with no return within ``max_range_m`` or when the sensor does not look down.
        """
        plant = self._plant
        plant.SetPositions(self._plant_context, np.asarray(plant_q, dtype=float))
        X_WV = plant.EvalBodyPoseInWorld(self._plant_context, self._uvms.vehicle_body)
        R_WV = X_WV.rotation().matrix()
        cos_tilt = float(R_WV[2, 2])
        if cos_tilt <= 0.0:
            return math.inf, cos_tilt
        p_WS = X_WV.translation() + R_WV @ self._p_VS
        return self._terrain.ray_intersection(p_WS, -R_WV[:, 2], max_range_m=self.max_range_m), cos_tilt

    def ideal_range_and_altitude(self, plant_q) -> tuple[float, float]:
        """Noise-free ``(range_m, altitude_m)`` at plant positions ``plant_q`` (``inf`` when out of range)."""
        range_m, cos_tilt = self.ray(plant_q)
        return range_m, (range_m * cos_tilt if math.isfinite(range_m) else math.inf)

    def sample_index(self, t_s: float) -> int:
        """Index k of the sample taken at time ``t_s`` [s] (the nearest multiple of the period)."""
        return max(0, round(t_s * self.rate_hz))

    def in_outage(self, t_s: float) -> bool:
        """Whether a sample at ``t_s`` [s] falls in a scheduled outage window ``[t_start_s, t_end_s)``."""
        return any(a <= t_s < b for a, b in self.outages_s)

    def draw(self, k: int) -> tuple[bool, float]:
        """``(dropout, standard normal)`` of sample k: a pure function of ``(seed, k)``."""
        rng = np.random.default_rng([self.seed, int(k)])
        u, n = rng.random(), rng.standard_normal()
        return bool(u < self.dropout_probability), float(n)

    def reading(self, plant_q, k: int, last_altitude_m: float) -> tuple[float, float]:
        """``(altitude_m, valid)`` of sample k at ``plant_q``, given the held value ``last_altitude_m``."""
        # Skipping the draw when it cannot matter keeps this a pure function of (seed, k) and saves ~13 us.
        dropout, n = (
            self.draw(k) if (self.noise_std_m > 0.0 or self.dropout_probability > 0.0) else (False, 0.0)
        )
        if dropout:
            return float(last_altitude_m), 0.0
        range_m, cos_tilt = self.ray(plant_q)
        if not math.isfinite(range_m):
            return self.max_range_m, 0.0
        range_m = max(0.0, range_m + self.noise_std_m * n)
        return range_m * cos_tilt, 1.0

    # ----- the event --------------------------------------------------------------------------------
    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        t = context.get_time()
        k = max(0, math.floor(t * self.rate_hz + 1e-6))
        if k == context.get_discrete_state(self._index_state).GetAtIndex(0):
            return
        discrete_state.get_mutable_vector(self._index_state).SetAtIndex(0, k)
        last = context.get_discrete_state(self._altitude_state).GetAtIndex(0)
        if self.in_outage(k * self.period_s):
            altitude_m = math.nan if self.outage_mode == "nan" else last
            discrete_state.get_mutable_vector(self._altitude_state).SetAtIndex(0, altitude_m)
            discrete_state.get_mutable_vector(self._valid_state).SetAtIndex(0, 0.0)
            return
        q = self.get_input_port(0).Eval(context)
        altitude_m, valid = self.reading(q, k, last)
        if valid > 0.0 or not self.dropout_probability > 0.0 or not self.draw(k)[0]:
            discrete_state.get_mutable_vector(self._fresh_time_state).SetAtIndex(0, t)
        discrete_state.get_mutable_vector(self._altitude_state).SetAtIndex(0, altitude_m)
        discrete_state.get_mutable_vector(self._valid_state).SetAtIndex(0, valid)

    def _calc_age(self, context: Context, output: BasicVector) -> None:
        fresh_t = context.get_discrete_state(self._fresh_time_state).GetAtIndex(0)
        output.SetAtIndex(0, max(0.0, context.get_time() - fresh_t))
