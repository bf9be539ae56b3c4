"""The one seam where mission 1 chooses how the UVMS moves (``uvms.plant.mode``), the dynamic UVMS as one
subsystem, and the dynamic mode's logs and numbers."""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import ExternallyAppliedSpatialForceMultiplexer, Propeller, PropellerInfo
from pydrake.systems.framework import BasicVector, Context, Diagram, DiagramBuilder, LeafSystem

from controllers.se3 import cross3, rotation_log
from diagrams.plants.hull_contact import HullContact, pose_from_floating
from diagrams.plants.uvms import Uvms
from diagrams.plants.uvms_dynamics import (
    ContactGeometry,
    DynamicUvms,
    HullHydro,
    ThrusterLayout,
    add_dynamic_uvms,
)
from diagrams.scenario import Scenario, UvmsPlantConfig
from diagrams.systems.hydrodynamics import Hydrodynamics, hull_state
from diagrams.systems.integrator import KinematicIntegrator
from diagrams.systems.whole_body_controller import LowLevelGains, WholeBodyController

DYNAMIC_SIGNALS = (
    "thrust",
    "saturated",
    "arm_torque",
    "hull_wrench_B",
    "hull_hydro_wrench_B",
    "contact_wrench_W",
    "contact_force_n",
    "twist_V",
    "landed",
    "hull_touching",
    "hull_settled",
)
"""The dynamic UVMS's outputs every dynamic run logs (besides ``q`` and ``world``)."""
RESTING_SETTLE_S = 1.0
"""The hull rests on the seabed this long after the thrusters' ramp ends [s] (the pads first take load,
then the hull sinks onto them and rocks to rest)."""
TOUCHDOWN_DEFINITION = (
    "touchdown: the first instant the seabed's contact force on the hull's skids is positive "
    "(the plant's hydroelastic contact results); landing end: the first row of fixed_base_manipulation, "
    "which the supervisor enters only once the hull is settled (skids loaded with at least the "
    "settle.min_load_fraction of the net weight, hull speed and angular rate below settle.max_speed_m_s "
    "and settle.max_rate_rad_s, for settle.dwell_s, from the measured state)"
)
"""What the dynamic summary's ``touchdown`` and ``landing end`` mean (summary.json states it)."""


def is_dynamic(scenario: Scenario) -> bool:
    return scenario.uvms.plant.mode == "dynamic"


def thruster_layout(p: UvmsPlantConfig) -> ThrusterLayout:
    t = p.thrusters
    return ThrusterLayout(
        np.array([c.position_m for c in t], dtype=float),
        np.array([np.asarray(c.direction, float) / np.linalg.norm(c.direction) for c in t]),
        np.array([c.moment_ratio_m for c in t], dtype=float),
        np.array([c.max_thrust_n for c in t], dtype=float),
    )


def hull_hydro(p: UvmsPlantConfig) -> HullHydro:
    h = p.hull
    return HullHydro(
        mass_kg=h.mass_kg,
        linear_damping=tuple(h.linear_damping),
        quadratic_damping=tuple(h.quadratic_damping),
        added_mass=tuple(h.added_mass),
        net_weight_in_water_n=h.net_weight_in_water_n,
    )


class MeasuredUvms(LeafSystem):
    """Input ``state`` (the dynamic plant's) and ``contact_results``; outputs ``q`` (its positions, the
    kinematic model's layout), ``twist_V`` (the hull's measured twist ``[omega_V; v_V]`` in the vehicle
    frame), ``world`` (the kinematic world's signals: current [m/s], in contact, hull clearance [m]),
    ``contact_wrench_W`` (the seabed's wrench on the hull about its origin, world [N m; N]) and
    ``contact_force_n`` (its vertical component [N])."""

    def __init__(self, dyn: DynamicUvms, kinematic: Uvms, contact: HullContact, current_W):
        super().__init__()
        self._dyn = dyn
        plant = dyn.plant
        self._nq = plant.num_positions()
        if not (
            np.array_equal(dyn.vehicle_position_indices, kinematic.vehicle_position_indices)
            and np.array_equal(dyn.arm_position_indices, kinematic.arm_position_indices)
            and self._nq == kinematic.plant.num_positions()
        ):
            raise RuntimeError("the dynamic and kinematic UVMS plants order their positions differently")
        self._contact = contact
        self._current = np.asarray(current_W, dtype=float).reshape(3)
        self._skids = set(dyn.skid_geometries)
        self._vehicle = dyn.vehicle_body
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self._results = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        )
        # q and the twist come from the state alone (the contact results of a live plant depend on its
        # inputs: declared so, the TPIK's loop through q would read as an algebraic loop)
        state_only = {self.input_port_ticket(self._state.get_index())}
        self.DeclareVectorOutputPort(
            "q",
            self._nq,
            lambda c, o: o.SetFromVector(self._state.Eval(c)[: self._nq]),
            prerequisites_of_calc=state_only,
        )
        self.DeclareVectorOutputPort(
            "twist_V",
            6,
            lambda c, o: o.SetFromVector(hull_state(self._state.Eval(c), dyn)[2]),
            prerequisites_of_calc=state_only,
        )
        self.DeclareVectorOutputPort("world", 5, self._calc_world)
        # the contact wrench once a step: the other outputs read its (cached) port
        self._wrench = self.DeclareVectorOutputPort(
            "contact_wrench_W", 6, lambda c, o: o.SetFromVector(self.contact_wrench_W(c))
        )
        self.DeclareVectorOutputPort(
            "contact_force_n", 1, lambda c, o: o.SetFromVector([self._wrench.Eval(c)[5]])
        )

    def contact_wrench_W(self, context: Context) -> np.ndarray:
        results = self._results.Eval(context)
        x = self._state.Eval(context)
        p_WV = x[self._dyn.vehicle_position_indices[4:]]
        w = np.zeros(6)
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            sign = 1.0 if surface.id_M() in self._skids else -1.0  # F_Ac_W acts on geometry M's body
            F = info.F_Ac_W()
            f = sign * F.translational()
            tau = sign * F.rotational() + cross3(surface.centroid() - p_WV, f)
            w += np.concatenate([tau, f])
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            sign = 1.0 if info.bodyA_index() == self._vehicle.index() else -1.0
            f = sign * info.contact_force()
            w += np.concatenate([cross3(info.contact_point() - p_WV, f), f])
        return w

    def _calc_world(self, context: Context, output: BasicVector) -> None:
        x = self._state.Eval(context)
        R, p = pose_from_floating(x[self._dyn.vehicle_position_indices])
        h, _ = self._contact.clearance(R, p)
        touching = 1.0 if self._wrench.Eval(context)[5] > 0.0 else 0.0
        output.SetFromVector([*self._current, touching, h])


class SkidLoadWatch(LeafSystem):
    """The skids' load switch and the settle watch of the dynamic hull, from the measured state.

    Inputs ``contact_force_n`` (the seabed's vertical force on the hull [N]) and ``twist_V`` (the hull's
    measured twist ``[omega_V; v_V]``). Every ``period_s`` it updates, and outputs (from its state: one
    period behind, so its outputs never depend on the plant's inputs): ``hull_touching`` (1.0 while the
    skids carry load), ``hull_touching_s`` (how long they have [s]) and ``hull_settled`` (1.0 once the
    skids have carried at least ``min_load_n`` with ``|v_V| <= max_speed_m_s`` and ``|omega_V| <=
    max_rate_rad_s`` for ``dwell_s`` without a break; 0.0 again as soon as one fails)."""

    def __init__(
        self, period_s: float, min_load_n: float, max_speed_m_s: float, max_rate_rad_s: float, dwell_s: float
    ):
        super().__init__()
        self._limits = (float(min_load_n), float(max_speed_m_s), float(max_rate_rad_s), float(dwell_s))
        self._force = self.DeclareVectorInputPort("contact_force_n", 1)
        self._twist = self.DeclareVectorInputPort("twist_V", 6)
        # [time the load came (-1: none), time the settle condition began (-1: not met)]
        self._since = self.DeclareDiscreteState(BasicVector([-1.0, -1.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period_s), 0.0, self._update)
        deps = {self.time_ticket(), self.discrete_state_ticket(self._since)}
        self.DeclareVectorOutputPort(
            "hull_touching",
            1,
            lambda c, o: o.SetFromVector([1.0 if self._get(c)[0] >= 0.0 else 0.0]),
            prerequisites_of_calc=deps,
        )
        self.DeclareVectorOutputPort(
            "hull_touching_s",
            1,
            lambda c, o: o.SetFromVector([self._held_s(c, 0)]),
            prerequisites_of_calc=deps,
        )
        self.DeclareVectorOutputPort(
            "hull_settled",
            1,
            lambda c, o: o.SetFromVector(
                [1.0 if self._get(c)[1] >= 0.0 and self._held_s(c, 1) >= self._limits[3] - 1e-9 else 0.0]
            ),
            prerequisites_of_calc=deps,
        )

    def _get(self, context: Context) -> np.ndarray:
        return context.get_discrete_state(self._since).get_value()

    def _held_s(self, context: Context, i: int) -> float:
        since = self._get(context)[i]
        return 0.0 if since < 0.0 else max(0.0, context.get_time() - since)

    def settled_now(self, force_n: float, twist_V: np.ndarray) -> bool:
        min_load, v_max, w_max, _ = self._limits
        return bool(
            force_n >= min_load
            and np.linalg.norm(twist_V[3:]) <= v_max
            and np.linalg.norm(twist_V[:3]) <= w_max
        )

    def _update(self, context: Context, state) -> None:
        t = context.get_time()
        since = self._get(context).copy()
        F = float(self._force.Eval(context)[0])
        since[0] = (since[0] if since[0] >= 0.0 else t) if F > 0.0 else -1.0
        ok = self.settled_now(F, self._twist.Eval(context))
        since[1] = (since[1] if since[1] >= 0.0 else t) if ok else -1.0
        state.get_mutable_vector(self._since).SetFromVector(since)


def _R_VP(d: np.ndarray) -> RotationMatrix:
    """A propeller frame P whose z axis (Drake's ``Propeller`` pushes along it) is the thrust ``d``."""
    e_z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(e_z, d)
    s, c = float(np.linalg.norm(axis)), float(e_z @ d)
    if s < 1e-12:
        return RotationMatrix() if c > 0 else RotationMatrix.MakeXRotation(np.pi)
    return RotationMatrix(AngleAxis(float(np.arctan2(s, c)), axis / s))


def make_uvms_dynamics(scenario: Scenario, kinematic: Uvms, contact: HullContact, q0: np.ndarray) -> Diagram:
    """The dynamic UVMS started at rest at the kinematic positions ``q0``: input ``ydot`` (the TPIK's
    command); outputs ``q`` (measured positions), ``world`` and :data:`DYNAMIC_SIGNALS`."""
    u = scenario.uvms
    p = u.plant
    h = p.time_step_s
    builder = DiagramBuilder()
    dyn = add_dynamic_uvms(
        builder,
        h,
        kinematic.terrain,  # one seabed: the kinematic model's (the sensors', the clearance's)
        hull_hydro(p),
        ContactGeometry(friction_coefficient=u.contact.friction_coefficient),
        q_trim=q0,
    )
    plant = dyn.plant
    plant.SetDefaultPositions(np.asarray(q0, dtype=float))
    layout = thruster_layout(p)
    infos = [
        # thrust ratio 1: the command is the thrust [N]
        PropellerInfo(dyn.vehicle_body.index(), RigidTransform(_R_VP(d), pos), 1.0, float(k))
        for pos, d, k in zip(layout.positions_m, layout.directions, layout.moment_ratios_m, strict=True)
    ]
    propellers = builder.AddNamedSystem("thrusters", Propeller(infos))
    water = builder.AddNamedSystem("hydrodynamics", Hydrodynamics(dyn, u.current_m_s, h))
    c = p.controller
    gains = LowLevelGains(
        c.vehicle_kp_1_s,
        c.vehicle_ki_1_s2,
        c.arm_kp_1_s,
        c.arm_ki_1_s2,
        c.landed_ramp_s,
        press_n=c.landed_press_n,
        hold_attitude=c.landed_hold_attitude,
        hold_kp_1_s2=c.landed_hold_kp_1_s2,
        hold_kd_1_s=c.landed_hold_kd_1_s,
        heave_kd_1_s=c.landed_heave_kd_1_s,
        landed_zero_twist=c.landed_zero_twist,
    )
    controller = builder.AddNamedSystem("low_level", WholeBodyController(dyn, layout, gains, h))
    st = p.settle
    watch = builder.AddNamedSystem(
        "skid_load",
        SkidLoadWatch(
            scenario.dt_s,
            st.min_load_fraction * p.hull.net_weight_in_water_n,
            st.max_speed_m_s,
            st.max_rate_rad_s,
            st.dwell_s,
        ),
    )
    forces = builder.AddNamedSystem("spatial_forces", ExternallyAppliedSpatialForceMultiplexer(2))
    measured = builder.AddNamedSystem("measured", MeasuredUvms(dyn, kinematic, contact, u.current_m_s))
    builder.Connect(plant.get_state_output_port(), water.GetInputPort("state"))
    builder.Connect(plant.get_state_output_port(), controller.GetInputPort("state"))
    builder.Connect(plant.get_state_output_port(), measured.GetInputPort("state"))
    builder.Connect(plant.get_contact_results_output_port(), measured.GetInputPort("contact_results"))
    builder.Connect(plant.get_body_poses_output_port(), propellers.get_body_poses_input_port())
    builder.Connect(controller.GetOutputPort("thrust"), propellers.get_command_input_port())
    builder.Connect(propellers.get_spatial_forces_output_port(), forces.get_input_port(0))
    builder.Connect(water.GetOutputPort("spatial_forces"), forces.get_input_port(1))
    builder.Connect(forces.get_output_port(), plant.get_applied_spatial_force_input_port())
    builder.Connect(controller.GetOutputPort("arm_torque"), plant.get_actuation_input_port(dyn.instance))
    builder.Connect(measured.GetOutputPort("contact_force_n"), controller.GetInputPort("skid_load_n"))
    builder.Connect(measured.GetOutputPort("contact_force_n"), watch.GetInputPort("contact_force_n"))
    builder.Connect(measured.GetOutputPort("twist_V"), watch.GetInputPort("twist_V"))
    builder.ExportInput(controller.GetInputPort("ydot"), "ydot")
    for port in ("q", "world", "twist_V", "contact_wrench_W", "contact_force_n"):
        builder.ExportOutput(measured.GetOutputPort(port), port)
    for port in ("thrust", "saturated", "hull_wrench_B", "landed"):
        builder.ExportOutput(controller.GetOutputPort(port), port)
    builder.ExportOutput(plant.get_net_actuation_output_port(dyn.instance), "arm_torque")
    builder.ExportOutput(water.GetOutputPort("hull_wrench_B"), "hull_hydro_wrench_B")
    for port in ("hull_touching", "hull_touching_s", "hull_settled"):
        builder.ExportOutput(watch.GetOutputPort(port), port)
    diagram = builder.Build()
    diagram.set_name("uvms_dynamics")
    diagram.dynamic_uvms = dyn  # the controller holds a non-owning reference to the plant: keep it alive
    diagram.allocation_matrix = controller.allocation_matrix
    return diagram


def add_uvms_motion(
    builder: DiagramBuilder, scenario: Scenario, uvms: Uvms, command_map, q0, view, world, contact
):
    """The subsystem that moves the UVMS: input ``ydot``, outputs ``q`` and ``world``. ``kinematic``: the
    kinematic integrator with the sea world (named ``integrator``, as before this seam); ``dynamic``:
    :func:`make_uvms_dynamics` (named ``uvms_dynamics``)."""
    if not is_dynamic(scenario):
        return builder.AddNamedSystem(
            "integrator",
            KinematicIntegrator(uvms.plant, command_map, q0, scenario.dt_s, plant_view=view, world=world),
        )
    return builder.AddNamedSystem("uvms_dynamics", make_uvms_dynamics(scenario, uvms, contact, q0))


def log_dynamics(motion, loggers) -> None:
    """In dynamic mode, log :data:`DYNAMIC_SIGNALS`."""
    if motion.get_name() != "uvms_dynamics":
        return
    for name in DYNAMIC_SIGNALS:
        loggers.add(name, motion.GetOutputPort(name))


def assemble_dynamics_log(sim, logs: dict, log: dict) -> None:
    """Add the dynamic keys to a UVMS run's named log (nothing in kinematic mode)."""
    if not is_dynamic(sim.scenario):
        return
    log["thrust_n"] = logs["thrust"][1]
    log["thrust_saturated"] = logs["saturated"][1][:, 0]
    log["torque_saturated"] = logs["saturated"][1][:, 1]
    log["arm_torque_n_m"] = logs["arm_torque"][1]
    log["hull_wrench_B"] = logs["hull_wrench_B"][1]
    log["hull_hydro_wrench_B"] = logs["hull_hydro_wrench_B"][1]
    log["contact_wrench_W"] = logs["contact_wrench_W"][1]
    log["contact_force_n"] = logs["contact_force_n"][1][:, 0]
    log["nu_measured"] = logs["twist_V"][1]
    log["landed"] = logs["landed"][1][:, 0]
    log["skids_loaded"] = logs["hull_touching"][1][:, 0]
    log["hull_settled"] = logs["hull_settled"][1][:, 0]


def dynamics_metrics(sim, log: dict, k_touch: int | None) -> dict | None:
    """The dynamic run's numbers: thrust and torque use of their limits, saturation, the contact force
    against the net weight while landed, the hull's depth inside the terrain, the vehicle's motion
    from touchdown, the twist tracking."""
    if not is_dynamic(sim.scenario):
        return None
    p = sim.scenario.uvms.plant
    layout = thruster_layout(p)
    dyn = sim.extra["dynamic_uvms"]
    thrust_use = np.abs(log["thrust_n"]) / layout.max_thrust_n
    torque_use = np.abs(log["arm_torque_n_m"]) / dyn.effort_limit_n_m
    m: dict = {
        "time_step_s": p.time_step_s,
        "net_weight_in_water_n": p.hull.net_weight_in_water_n,
        "max_thrust_use": float(np.max(thrust_use)),
        "max_thrust_n": np.max(np.abs(log["thrust_n"]), axis=0).tolist(),
        "thrust_limit_n": layout.max_thrust_n.tolist(),
        "thrust_saturated_fraction": float(np.mean(log["thrust_saturated"] > 0.5)),
        "thrust_saturated_steps": int(np.count_nonzero(log["thrust_saturated"] > 0.5)),
        "max_torque_use": float(np.max(torque_use)),
        "max_torque_n_m": np.max(np.abs(log["arm_torque_n_m"]), axis=0).tolist(),
        "effort_limit_n_m": dyn.effort_limit_n_m.tolist(),
        "torque_saturated_steps": int(np.count_nonzero(log["torque_saturated"] > 0.5)),
        "within_saturation": bool(np.all(thrust_use <= 1.0 + 1e-9) and np.all(torque_use <= 1.0 + 1e-9)),
        "twist_tracking_rms": np.sqrt(np.mean((log["nu_measured"] - log["nu"]) ** 2, axis=0)).tolist(),
    }
    names = list(log["phase_names"])
    phase = log["phase"]
    F_all = log["contact_force_n"]
    contact = np.flatnonzero((F_all > 0.0) & (phase >= names.index("landing")))
    manip = np.flatnonzero(phase >= names.index("fixed_base_manipulation"))
    if k_touch is not None and contact.size and manip.size:
        k_first = int(contact[0])  # touchdown: the skids' first load
        k_end = int(manip[0])  # the landing's end: the hull settled
        landed = log["landed"] >= 1.0 - 1e-9
        k_rest = int(np.searchsorted(log["t"], log["t"][np.flatnonzero(landed)[0]] + RESTING_SETTLE_S))
        k_rest = min(k_rest, len(log["t"]) - 1)  # a run that ends within the settle
        F = F_all[k_end:]  # while landed: from the landing's end
        W = p.hull.net_weight_in_water_n
        dp, dr = _pose_change(log["X_WV"][k_touch:])
        dp_rest, dr_rest = _pose_change(log["X_WV"][k_rest:])
        dp_first, dr_first = _pose_change(log["X_WV"][k_first:])
        dp_end, dr_end = _pose_change(log["X_WV"][k_end:])
        V = log["nu_measured"][k_first:k_end]
        c = p.controller
        m["landed"] = {
            "touchdown_definition": TOUCHDOWN_DEFINITION,
            "bound_measured_from": "first_contact_force",
            "touchdown_t_s": float(log["t"][k_touch]),
            "first_contact_force_t_s": float(log["t"][k_first]),
            "landing_end_t_s": float(log["t"][k_end]),
            "settle_time_s": float(log["t"][k_end] - log["t"][k_first]),
            "touchdown_speed_m_s": float(np.linalg.norm(log["nu_measured"][k_first, 3:])),
            "max_speed_after_touchdown_m_s": float(np.max(np.linalg.norm(V[:, 3:], axis=1), initial=0.0)),
            "max_rate_after_touchdown_rad_s": float(np.max(np.linalg.norm(V[:, :3], axis=1), initial=0.0)),
            "settle": {
                "max_speed_m_s": p.settle.max_speed_m_s,
                "max_rate_rad_s": p.settle.max_rate_rad_s,
                "dwell_s": p.settle.dwell_s,
                "min_load_fraction": p.settle.min_load_fraction,
            },
            "press_n": c.landed_press_n,
            "hold_attitude": c.landed_hold_attitude,
            "resting_from_t_s": float(log["t"][k_end]),
            "contact_force_mean_n": float(np.mean(F)),
            "contact_force_min_n": float(np.min(F)),
            "contact_force_max_n": float(np.max(F)),
            "contact_force_max_error_fraction": float(np.max(np.abs(F - W)) / W),
            "contact_force_mean_error_fraction": float(abs(np.mean(F) - W) / W),
            "max_depth_in_terrain_m": float(max(0.0, -np.min(log["hull_clearance_m"][k_first:]))),
            "vehicle_position_change_m": dp,
            "vehicle_rotation_change_deg": float(np.rad2deg(dr)),
            "from_first_contact_force": {
                "vehicle_position_change_m": dp_first,
                "vehicle_rotation_change_deg": float(np.rad2deg(dr_first)),
            },
            "from_landing_end": {
                "vehicle_position_change_m": dp_end,
                "vehicle_rotation_change_deg": float(np.rad2deg(dr_end)),
            },
            "from_rest": {
                "vehicle_position_change_m": dp_rest,
                "vehicle_rotation_change_deg": float(np.rad2deg(dr_rest)),
            },
            "within_bound": bool(dp_first <= 0.01 and np.rad2deg(dr_first) <= 0.5),
        }
    else:
        m["landed"] = None
    return m


def _pose_change(X: np.ndarray) -> tuple[float, float]:
    dp = float(np.max(np.linalg.norm(X[:, :3, 3] - X[0, :3, 3], axis=1)))
    dr = max(float(np.linalg.norm(rotation_log(X[0, :3, :3].T @ Xk[:3, :3]))) for Xk in X)
    return dp, dr
