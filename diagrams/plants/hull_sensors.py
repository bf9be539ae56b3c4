"""The UVMS's landing sensors: downward range beams at the hull's corners and the skids' contact switch.

``MultiBeamSensor`` casts one ray per beam from its origin ``o_i`` on the hull bottom (in V) along -z_V
onto the analytic ``Terrain`` (exact ``Terrain.ray_intersection``, as the altimeter), each beam sampled
at its own rate ``rate_hz[i]`` (at ``t = k / rate_hz[i]``, ticked with the control loop) and held between
samples; its range [m] goes out as measured along the beam, with its age [s]. ``ContactSwitch`` closes
when the hull's bottom face is within the contact tolerance of the seabed (the skids touch).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from diagrams.plants.hull_contact import HullContact, pose_from_floating
from diagrams.plants.uvms import HULL_CENTRE_V, HULL_SIZE_M, Uvms


def beam_origin_error(
    origin_V, hull_size_m=HULL_SIZE_M, hull_centre_V=HULL_CENTRE_V, tolerance_m: float = 1e-6
) -> str | None:
    """Why ``origin_V`` [m] is not on the hull's bottom face (None when it is)."""
    lx, ly, lz = (float(c) / 2 for c in hull_size_m)
    cx, cy, cz = (float(c) for c in hull_centre_V)
    x, y, z = (float(c) for c in origin_V)
    if not (abs(x - cx) <= lx + tolerance_m and abs(y - cy) <= ly + tolerance_m):
        return (
            f"({x}, {y}) is outside the hull's bottom face x in [{cx - lx:g}, {cx + lx:g}],"
            f" y in [{cy - ly:g}, {cy + ly:g}] m"
        )
    if abs(z - (cz - lz)) > tolerance_m:
        return f"z = {z} m is not on the hull's bottom face z = {cz - lz:g} m"
    return None


class MultiBeamSensor(LeafSystem):
    """Input ``q`` (plant positions); outputs ``range_m`` (n) [m], the held range of each beam (``inf``
    with no return within ``max_range_m``: the beam reads nothing), and ``age_s`` (n) [s], how old each
    held sample is. ``noise_std_m``: Gaussian noise of a range, a pure function of ``(seed, beam, k)``."""

    def __init__(
        self,
        uvms: Uvms,
        origins_V,
        rates_hz,
        tick_period_s: float,
        noise_std_m: float = 0.0,
        seed: int = 0,
        max_range_m: float = 50.0,
    ) -> None:
        super().__init__()
        self.origins_V = np.array(origins_V, dtype=float).reshape(-1, 3)
        self.rates_hz = np.array(rates_hz, dtype=float).reshape(-1)
        self._rates = self.rates_hz.tolist()
        n = len(self.origins_V)
        if len(self.rates_hz) != n or n == 0:
            raise ValueError(f"need one rate per beam, got {n} origins and {len(self.rates_hz)} rates")
        if not np.all(self.rates_hz > 0.0):
            raise ValueError(f"every beam's rate_hz must be > 0, got {self.rates_hz.tolist()}")
        for i, o in enumerate(self.origins_V):
            why = beam_origin_error(o)
            if why is not None:
                raise ValueError(f"beam {i}: {why}")
        if not tick_period_s > 0.0 or noise_std_m < 0.0 or not max_range_m > 0.0:
            raise ValueError("need tick_period_s > 0, noise_std_m >= 0 and max_range_m > 0")
        self._uvms = uvms
        self._terrain = uvms.terrain
        self._q_idx = np.asarray(uvms.vehicle_position_indices, dtype=int)
        self.noise_std_m = float(noise_std_m)
        self.seed = int(seed)
        self.max_range_m = float(max_range_m)
        self._q = self.DeclareVectorInputPort("q", uvms.plant.num_positions())
        self._range = self.DeclareDiscreteState(BasicVector(np.full(n, math.inf)))
        self._index = self.DeclareDiscreteState(BasicVector(np.full(n, -1.0)))
        self._sampled_at = self.DeclareDiscreteState(BasicVector(np.zeros(n)))
        self.DeclareStateOutputPort("range_m", self._range)
        self.DeclareVectorOutputPort(
            "age_s", n, self._calc_age, {self.time_ticket(), self.discrete_state_ticket(self._sampled_at)}
        )
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclarePeriodicDiscreteUpdateEvent(float(tick_period_s), 0.0, self._update)

    def ranges_m(self, plant_q) -> np.ndarray:
        """Noise-free range of every beam at plant positions ``plant_q`` [m] (``inf``: no return)."""
        R, p = pose_from_floating(np.asarray(plant_q, dtype=float)[self._q_idx])
        if R[2, 2] <= 0.0:
            return np.full(len(self.origins_V), math.inf)
        down = -R[:, 2]
        return np.array(
            [
                self._terrain.ray_intersection(p + R @ o, down, max_range_m=self.max_range_m)
                for o in self.origins_V
            ]
        )

    def _update(self, context: Context, state: DiscreteValues) -> None:
        t = context.get_time()
        # plain floats: most control ticks sample no beam, and numpy's overhead would dominate them
        k = [math.floor(t * r + 1e-6) for r in self._rates]
        last = context.get_discrete_state(self._index).get_value().tolist()
        due = [i for i in range(len(k)) if k[i] != last[i]]
        if not due:
            return
        R, p = pose_from_floating(self._q.Eval(context)[self._q_idx])
        ranges = context.get_discrete_state(self._range).get_value().copy()
        sampled = context.get_discrete_state(self._sampled_at).get_value().copy()
        for i in due:
            r = math.inf
            if R[2, 2] > 0.0:
                r = self._terrain.ray_intersection(p + R @ self.origins_V[i], -R[:, 2], self.max_range_m)
            if math.isfinite(r) and self.noise_std_m > 0.0:
                noise = np.random.default_rng([self.seed, i, k[i]]).standard_normal()
                r = max(0.0, r + self.noise_std_m * float(noise))
            ranges[i] = r
            sampled[i] = t
        state.get_mutable_vector(self._range).SetFromVector(ranges)
        state.get_mutable_vector(self._index).SetFromVector(np.array(k, dtype=float))
        state.get_mutable_vector(self._sampled_at).SetFromVector(sampled)

    def _calc_age(self, context: Context, output: BasicVector) -> None:
        sampled = context.get_discrete_state(self._sampled_at).get_value()
        output.SetFromVector(np.maximum(0.0, context.get_time() - sampled))


class ContactSwitch(LeafSystem):
    """The skids' contact switch: input ``q``; outputs ``touching`` (1): 1.0 while the hull's clearance
    is at most the contact tolerance (``HullContact``), else 0.0; and ``closed_s`` (1) [s]: how long the
    switch has been closed (0 while open; ticked every ``tick_period_s``, so one step behind)."""

    def __init__(self, uvms: Uvms, contact: HullContact, tick_period_s: float) -> None:
        super().__init__()
        if not tick_period_s > 0.0:
            raise ValueError(f"tick_period_s must be > 0, got {tick_period_s}")
        self._contact = contact
        self._last: tuple = (b"", False)
        self._q_idx = np.asarray(uvms.vehicle_position_indices, dtype=int)
        self._q = self.DeclareVectorInputPort("q", uvms.plant.num_positions())
        self.DeclareVectorOutputPort("touching", 1, self._calc)
        self._closed_at = self.DeclareDiscreteState(BasicVector([-1.0]))  # time it closed, -1: open
        self.DeclareVectorOutputPort(
            "closed_s",
            1,
            self._calc_closed,
            {self.time_ticket(), self.discrete_state_ticket(self._closed_at)},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(float(tick_period_s), 0.0, self._update)

    def touching(self, plant_q) -> bool:
        q = np.asarray(plant_q, dtype=float)
        key = q.tobytes()  # the output and the update ask at the same positions every step
        if key != self._last[0]:
            R, p = pose_from_floating(q[self._q_idx])
            self._last = (key, self._contact.clearance(R, p)[0] <= self._contact.params.tolerance_m)
        return self._last[1]

    def _calc(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, 1.0 if self.touching(self._q.Eval(context)) else 0.0)

    def _update(self, context: Context, state: DiscreteValues) -> None:
        closed_at = context.get_discrete_state(self._closed_at).GetAtIndex(0)
        if not self.touching(self._q.Eval(context)):
            state.get_mutable_vector(self._closed_at).SetAtIndex(0, -1.0)
        elif closed_at < 0.0:
            state.get_mutable_vector(self._closed_at).SetAtIndex(0, context.get_time())

    def _calc_closed(self, context: Context, output: BasicVector) -> None:
        closed_at = context.get_discrete_state(self._closed_at).GetAtIndex(0)
        output.SetAtIndex(0, 0.0 if closed_at < 0.0 else max(0.0, context.get_time() - closed_at))
