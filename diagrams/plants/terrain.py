"""The seabed of mission 1: an analytic smooth terrain z = h(x, y), its exact ray intersection and mesh.

Plain numpy, no Drake. World frame W, z up, metres. The height is

    h(x, y) = base_depth_m + slope_x * dx + slope_y * dy
              + sum_i a_i (sin(k_i . (dx, dy) + phi_i) - sin(phi_i)),   (dx, dy) = (x, y) - reference_xy_m

so ``base_depth_m`` is exactly the height at ``reference_xy_m`` whatever the undulations. The
default is the lab's scene: it passes 0.1 m (the nodule's radius) under the nodule centre
``[12.2025, 37.3748, -39.8860]``, is at about -39.66 m at the navigation goal (10.5, 37.5)
(the lab's logged run: about -39.6 m) and at about -39.54 m under the start (8.5, 38.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

NODULE_RADIUS_M = 0.1
"""Radius of the nodule resting on the seabed (a sphere) [m]."""

_DEFAULT_REFERENCE_XY_M = (12.2025, 37.3748)
_DEFAULT_BASE_DEPTH_M = -39.8860 - NODULE_RADIUS_M


@dataclass(frozen=True)
class Undulation:
    """One sinusoidal swell ``amplitude_m * sin(k . d + phase_rad)`` of the seabed.

    ``wavelength_m`` along the horizontal direction at ``direction_rad`` from world x (about z).
    """

    amplitude_m: float
    wavelength_m: float
    direction_rad: float
    phase_rad: float

    def __post_init__(self) -> None:
        if not self.wavelength_m > 0.0:
            raise ValueError(f"wavelength_m must be > 0, got {self.wavelength_m}")

    @property
    def wavevector_rad_m(self) -> tuple[float, float]:
        """``(k_x, k_y)`` [rad/m]."""
        k = 2.0 * math.pi / self.wavelength_m
        return (k * math.cos(self.direction_rad), k * math.sin(self.direction_rad))


@dataclass(frozen=True)
class Ridge:
    """A ridge on the seabed: ``height_m * exp(-u^2 / (2 width_m^2))`` with ``u`` the horizontal
    distance [m] from its crest, the line through ``point_xy_m`` along ``direction_rad`` (from world x)."""

    height_m: float
    width_m: float
    point_xy_m: tuple[float, float]
    direction_rad: float

    def __post_init__(self) -> None:
        if not self.width_m > 0.0:
            raise ValueError(f"width_m must be > 0, got {self.width_m}")

    @property
    def normal_xy(self) -> tuple[float, float]:
        """Horizontal unit vector across the crest (``u`` grows along it)."""
        return (-math.sin(self.direction_rad), math.cos(self.direction_rad))

    def offset_m(self, x, y):
        """``u`` [m]: signed horizontal distance of ``(x, y)`` from the crest (vectorised)."""
        nx, ny = self.normal_xy
        return nx * (np.asarray(x, dtype=float) - self.point_xy_m[0]) + ny * (
            np.asarray(y, dtype=float) - self.point_xy_m[1]
        )


_DEFAULT_UNDULATIONS = (
    Undulation(amplitude_m=0.25, wavelength_m=11.0, direction_rad=0.35, phase_rad=3.0),
    Undulation(amplitude_m=0.06, wavelength_m=4.3, direction_rad=2.1, phase_rad=1.0),
)


@dataclass(frozen=True)
class Terrain:
    """A smooth seabed ``z = h(x, y)`` [m]: a plane through ``(reference_xy_m, base_depth_m)`` plus swells.

    ``slope_x``, ``slope_y``: dimensionless (dz/dx, dz/dy) of the plane. ``Terrain.flat(z_m)`` and
    ``Terrain.plane(...)`` build the analytic special cases.
    """

    base_depth_m: float = _DEFAULT_BASE_DEPTH_M
    slope_x: float = -0.08
    slope_y: float = 0.02
    undulations: tuple[Undulation, ...] = _DEFAULT_UNDULATIONS
    reference_xy_m: tuple[float, float] = _DEFAULT_REFERENCE_XY_M
    ridges: tuple[Ridge, ...] = field(default=(), repr=False)
    """Ridges added on top (mission 1's relief scenario): the height at the reference includes them."""

    @classmethod
    def flat(cls, z_m: float) -> Terrain:
        """A horizontal floor at height ``z_m``."""
        return cls(base_depth_m=z_m, slope_x=0.0, slope_y=0.0, undulations=())

    @classmethod
    def plane(
        cls, z_m: float, slope_x: float, slope_y: float, reference_xy_m: tuple[float, float] = (0.0, 0.0)
    ) -> Terrain:
        """The plane ``z = z_m + slope_x (x - x_ref) + slope_y (y - y_ref)``."""
        return cls(
            base_depth_m=z_m,
            slope_x=slope_x,
            slope_y=slope_y,
            undulations=(),
            reference_xy_m=tuple(float(c) for c in reference_xy_m),
        )

    # ----- the analytic height function and its derivatives -----------------------------------
    def _offsets(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        return (
            np.asarray(x, dtype=float) - self.reference_xy_m[0],
            np.asarray(y, dtype=float) - self.reference_xy_m[1],
        )

    def height_m(self, x, y) -> np.ndarray | float:
        """Seabed height ``h(x, y)`` [m] (vectorised: x and y broadcast; a float for scalars)."""
        dx, dy = self._offsets(x, y)
        z = self.base_depth_m + self.slope_x * dx + self.slope_y * dy
        for u in self.undulations:
            kx, ky = u.wavevector_rad_m
            z = z + u.amplitude_m * (np.sin(kx * dx + ky * dy + u.phase_rad) - math.sin(u.phase_rad))
        for r in self.ridges:
            z = z + r.height_m * np.exp(-0.5 * (r.offset_m(x, y) / r.width_m) ** 2)
        return float(z) if np.ndim(z) == 0 else z

    def height_at_m(self, x: float, y: float) -> float:
        """:meth:`height_m` of one point, in plain floats (a control step's sea-current check)."""
        dx, dy = x - self.reference_xy_m[0], y - self.reference_xy_m[1]
        z = self.base_depth_m + self.slope_x * dx + self.slope_y * dy
        for u in self.undulations:
            kx, ky = u.wavevector_rad_m
            z += u.amplitude_m * (math.sin(kx * dx + ky * dy + u.phase_rad) - math.sin(u.phase_rad))
        for r in self.ridges:
            z += r.height_m * math.exp(-0.5 * (float(r.offset_m(x, y)) / r.width_m) ** 2)
        return z

    def gradient(self, x, y) -> np.ndarray:
        """``(dh/dx, dh/dy)`` (dimensionless), shape ``broadcast(x, y).shape + (2,)``."""
        dx, dy = self._offsets(x, y)
        dx, dy = np.broadcast_arrays(dx, dy)
        gx = np.full(dx.shape, float(self.slope_x))
        gy = np.full(dx.shape, float(self.slope_y))
        for u in self.undulations:
            kx, ky = u.wavevector_rad_m
            c = u.amplitude_m * np.cos(kx * dx + ky * dy + u.phase_rad)
            gx = gx + c * kx
            gy = gy + c * ky
        for r in self.ridges:
            u = r.offset_m(x, y)
            g = -r.height_m * u / r.width_m**2 * np.exp(-0.5 * (u / r.width_m) ** 2)
            gx = gx + g * r.normal_xy[0]
            gy = gy + g * r.normal_xy[1]
        return np.stack([gx, gy], axis=-1)

    def normal(self, x, y) -> np.ndarray:
        """Upward unit normal ``(-h_x, -h_y, 1) / norm`` of the seabed, shape ``... + (3,)``."""
        g = self.gradient(x, y)
        n = np.concatenate([-g, np.ones(g.shape[:-1] + (1,))], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    @property
    def gradient_bound(self) -> float:
        """An upper bound of ``|grad h|`` over the whole plane (dimensionless)."""
        return (
            math.hypot(self.slope_x, self.slope_y)
            + sum(abs(u.amplitude_m) * 2.0 * math.pi / u.wavelength_m for u in self.undulations)
            + sum(abs(r.height_m) / r.width_m * math.exp(-0.5) for r in self.ridges)
        )

    @property
    def curvature_bound_1_m(self) -> float:
        """An upper bound of the Hessian's spectral norm of h over the whole plane [1/m]."""
        return sum(
            abs(u.amplitude_m) * (2.0 * math.pi / u.wavelength_m) ** 2 for u in self.undulations
        ) + sum(abs(r.height_m) / r.width_m**2 for r in self.ridges)

    # ----- ray casting ------------------------------------------------------------------------
    def ray_intersection(
        self, p_W, d_W, max_range_m: float = 100.0, tolerance_m: float = 1e-10, max_iterations: int = 10_000
    ) -> float:
        """Range [m] along the ray ``p_W + s d_W`` (``d_W`` normalised here) to its first terrain hit.

        Returns ``inf`` when there is no hit within ``max_range_m`` and ``0.0`` when ``p_W`` is on or
        below the seabed. Exact up to ``tolerance_m``: with ``f(s) = z(s) - h(x(s), y(s))`` (> 0
        above the seabed), the march takes steps that cannot pass the first root, each the larger
        of ``f / L`` (L: Lipschitz bound of f) and the positive root of the Taylor lower bound
        ``f + f' t - M t^2 / 2`` (M: bound of |f''|), which near a root is a Newton step from the
        safe side. Once the root is bracketed (or the steps fall below the tolerance), a
        safeguarded Newton/bisection solve shrinks the bracket to ``tolerance_m``.
        """
        p = np.asarray(p_W, dtype=float).reshape(3)
        d = np.asarray(d_W, dtype=float).reshape(3)
        n = float(np.linalg.norm(d))
        if not n > 0.0:
            raise ValueError("ray direction must be non-zero")
        d = d / n
        dxy = math.hypot(d[0], d[1])
        L = abs(d[2]) + self.gradient_bound * dxy
        M = self.curvature_bound_1_m * dxy * dxy

        # Scalar math on the ray (a few us per evaluation instead of numpy's tens).
        px, py, pz = (float(c) for c in p)
        ex, ey, ez = (float(c) for c in d)
        px -= self.reference_xy_m[0]
        py -= self.reference_xy_m[1]
        z0 = self.base_depth_m - sum(u.amplitude_m * math.sin(u.phase_rad) for u in self.undulations)
        waves = []
        for u in self.undulations:
            kx, ky = u.wavevector_rad_m
            # along the ray the phase is w0 + w1 s, and d(phase)/ds = w1
            waves.append((u.amplitude_m, kx * px + ky * py + u.phase_rad, kx * ex + ky * ey))
        h0, h1 = z0 + self.slope_x * px + self.slope_y * py, self.slope_x * ex + self.slope_y * ey
        ridges = []
        for r in self.ridges:
            # along the ray the distance from the crest is u0 + u1 s (metres)
            nx, ny = r.normal_xy
            u0 = nx * (px + self.reference_xy_m[0] - r.point_xy_m[0]) + ny * (
                py + self.reference_xy_m[1] - r.point_xy_m[1]
            )
            ridges.append((r.height_m, 1.0 / r.width_m**2, u0, nx * ex + ny * ey))

        def f_and_df(s: float) -> tuple[float, float]:
            f = pz + s * ez - h0 - h1 * s
            df = ez - h1
            for a, w0, w1 in waves:
                w = w0 + w1 * s
                f -= a * math.sin(w)
                df -= a * w1 * math.cos(w)
            for a, inv_w2, u0, u1 in ridges:
                u = u0 + u1 * s
                g = a * math.exp(-0.5 * u * u * inv_w2)
                f -= g
                df += g * u * inv_w2 * u1
            return f, df

        s, (f, df) = 0.0, f_and_df(0.0)
        if f <= 0.0:
            return 0.0
        if L == 0.0:  # horizontal ray over a flat floor, strictly above it
            return math.inf
        bracket = None
        for _ in range(max_iterations):
            step = f / L
            if M > 0.0:
                step = max(step, (df + math.sqrt(df * df + 2.0 * M * f)) / M)
            elif df < 0.0:
                step = max(step, f / -df)  # f is affine along the ray: this lands on the root
            if step < tolerance_m:
                step = tolerance_m  # within tolerance of a root, or grazing: probe just ahead
            s_next = s + step
            if s_next > max_range_m:
                f_end, _ = f_and_df(max_range_m)
                if f_end <= 0.0:
                    bracket = (s, max_range_m)
                    break
                return math.inf
            f_next, df_next = f_and_df(s_next)
            if f_next <= 0.0:
                bracket = (s, s_next)
                break
            s, f, df = s_next, f_next, df_next
        else:
            raise RuntimeError(f"ray_intersection did not converge in {max_iterations} steps")
        return self._solve_bracket(f_and_df, *bracket, tolerance_m)

    @staticmethod
    def _solve_bracket(f_and_df, a: float, b: float, tolerance_m: float) -> float:
        """Root of f in ``[a, b]``, ``f(a) > 0 >= f(b)``: Newton while inside and shrinking, else bisection.

        Starts from the end with the smaller ``|f|``; stops when a step is shorter than ``tolerance_m``.
        """
        fa, dfa = f_and_df(a)
        fb, dfb = f_and_df(b)
        if fb == 0.0:
            return b
        x, fx, dfx = (a, fa, dfa) if abs(fa) <= abs(fb) else (b, fb, dfb)
        dx_old = b - a
        for _ in range(200):
            newton = x - fx / dfx if dfx != 0.0 else math.nan
            if a <= newton <= b and abs(fx / dfx) < 0.5 * abs(dx_old):
                dx, x = fx / dfx, newton
            else:
                dx = 0.5 * (b - a)
                x = a + dx
            if abs(dx) < tolerance_m:
                return x
            dx_old = dx
            fx, dfx = f_and_df(x)
            if fx == 0.0:
                return x
            if fx > 0.0:
                a = x
            else:
                b = x
        return 0.5 * (a + b)

    # ----- mesh ---------------------------------------------------------------------------------
    def grid(self, x_range, y_range, resolution_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Vertex coordinates ``(xs, ys)`` [m] of the grid of ``write_obj`` (spacing <= resolution)."""
        (x0, x1), (y0, y1) = x_range, y_range
        if not (x1 > x0 and y1 > y0 and resolution_m > 0.0):
            raise ValueError("need x_range[1] > x_range[0], y_range[1] > y_range[0], resolution_m > 0")
        nx = max(1, math.ceil((x1 - x0) / resolution_m - 1e-9))
        ny = max(1, math.ceil((y1 - y0) / resolution_m - 1e-9))
        return np.linspace(x0, x1, nx + 1), np.linspace(y0, y1, ny + 1)

    def mesh(self, x_range, y_range, resolution_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(vertices (N, 3) [m], normals (N, 3), triangles (T, 3))``; anticlockwise seen from above."""
        xs, ys = self.grid(x_range, y_range, resolution_m)
        X, Y = np.meshgrid(xs, ys, indexing="xy")  # row j: y = ys[j]
        V = np.stack([X.ravel(), Y.ravel(), np.asarray(self.height_m(X, Y)).ravel()], axis=1)
        N = self.normal(X, Y).reshape(-1, 3)
        nx = xs.size
        j, i = np.meshgrid(np.arange(ys.size - 1), np.arange(nx - 1), indexing="ij")
        v00 = (j * nx + i).ravel()
        v10, v01, v11 = v00 + 1, v00 + nx, v00 + nx + 1
        tris = np.concatenate([np.stack([v00, v10, v11], axis=1), np.stack([v00, v11, v01], axis=1)])
        return V, N, tris

    def obj_text(self, x_range, y_range, resolution_m: float) -> str:
        """The Wavefront OBJ text ``write_obj`` writes."""
        V, N, T = self.mesh(x_range, y_range, resolution_m)
        lines = [
            "# tpik-lab seabed: generated by diagrams.plants.terrain.Terrain.write_obj, do not edit",
            f"# {self!r}" + (f" ridges={self.ridges!r}" if self.ridges else ""),
            f"# x_range_m={tuple(x_range)} y_range_m={tuple(y_range)} resolution_m={resolution_m}",
        ]
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in V]
        lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in N]
        lines += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in T + 1]
        return "\n".join(lines) + "\n"

    def write_obj(self, path, x_range, y_range, resolution_m: float) -> Path:
        """Write the seabed over ``x_range x y_range`` [m] as a Wavefront OBJ triangle mesh; return the path.

        Vertices on a regular grid (spacing <= ``resolution_m``), heights printed to 1e-6 m, analytic
        vertex normals, two triangles per cell (diagonal from (x0, y0) to (x1, y1)), counter-clockwise
        seen from above (faces point up).
        """
        path = Path(path)
        path.write_text(self.obj_text(x_range, y_range, resolution_m))
        return path


def read_obj_vertices_and_triangles(path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) and zero-based triangles (T, 3) of a triangle OBJ file (``v`` and ``f`` lines only)."""
    verts, tris = [], []
    for line in Path(path).read_text().splitlines():
        if line.startswith("v "):
            verts.append([float(c) for c in line.split()[1:4]])
        elif line.startswith("f "):
            tris.append([int(c.split("/")[0]) - 1 for c in line.split()[1:4]])
    return np.asarray(verts), np.asarray(tris, dtype=int)
