"""The arms' joint control in the dynamic cell: the TPIK command held and integrated into ``q_ref``, and
per arm a PID through Drake's inverse dynamics tracking ``[q_ref; qdot_ref]`` at the plant's rate."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Context, DiagramBuilder, DiscreteValues, LeafSystem
from pydrake.systems.primitives import DiscreteTimeIntegrator, MatrixGain, Multiplexer


@dataclass(frozen=True)
class JointGains:
    """Gains of the inverse-dynamics PID, the same on every joint: the controller cancels the model's
    inertia, so each joint's error obeys ``e''' + kd e'' + kp e' + ki e = 0`` (a disturbance torque
    enters divided by the joint's inertia). The defaults place the three poles at -40 rad/s
    (``(s + w)^3``: ``kd = 3 w``, ``kp = 3 w^2``, ``ki = w^3``): a 40 rad/s (6.4 Hz) bandwidth, a step of
    ``q_ref`` settled to 1 % in 0.21 s (``(1 + x + x^2/2) e^-x = 0.01`` at ``x = w t = 8.4``), ``w h`` = 0.04
    at the 1 ms plant step. 20 rad/s left 5.0e-3 rad of error in ex2_dynamic (the TPIK's first command is
    a 0.47 rad/s step of joint 6 from rest), 40 rad/s 2.2e-3 rad."""

    kp_1_s2: float = 4800.0
    """Position gain [1/s^2] (joint acceleration per rad of error)."""
    ki_1_s3: float = 64000.0
    """Integral gain [1/s^3]: removes the bar's weight, which the controllers' model lacks."""
    kd_1_s: float = 120.0
    """Velocity gain [1/s]."""


class JointReference(LeafSystem):
    """Discrete state ``[q_ref; qdot_ref]`` (n each). Every plant step ``time_step_s``: at each multiple of
    the control period ``control_period_s`` it first latches ``qdot_ref`` from the input ``ydot`` (the
    TPIK's command, evaluated only then), then ``q_ref += time_step_s * qdot_ref``: the reference is the
    exact integral of the command the TPIK sent. Outputs ``q_ref``, ``qdot_ref`` and ``reference`` (the
    state ``[q_ref; qdot_ref; step]``; :meth:`desired_state_selector` picks one arm's part)."""

    def __init__(self, q0: np.ndarray, arms: tuple[str, ...], time_step_s: float, control_period_s: float):
        super().__init__()
        q0 = np.asarray(q0, dtype=float)
        n = q0.size
        ratio = control_period_s / time_step_s
        if not (time_step_s > 0.0 and abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1):
            raise ValueError(
                f"the plant step {time_step_s} s must be > 0 and divide the control period"
                f" {control_period_s} s"
            )
        self._n = n
        self._h = float(time_step_s)
        self._ratio = int(round(ratio))
        self._ydot = self.DeclareVectorInputPort("ydot", n)
        # The step counter (last entry) says when a new command is due.
        self._state = self.DeclareDiscreteState(np.concatenate([q0, np.zeros(n), [0.0]]))
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self.Update)
        self.DeclareVectorOutputPort("q_ref", n, lambda c, o: o.SetFromVector(self._x(c)[:n]))
        self.DeclareVectorOutputPort("qdot_ref", n, lambda c, o: o.SetFromVector(self._x(c)[n : 2 * n]))
        # Read at every plant step by the joint controllers: a state port, no Python call.
        self.DeclareStateOutputPort("reference", self._state)
        self.arms = tuple(arms)

    def desired_state_selector(self, arm: str) -> np.ndarray:
        """The matrix (14 x state size) picking ``arm``'s ``[q_ref; qdot_ref]`` from ``reference``."""
        n, per_arm = self._n, self._n // len(self.arms)
        i = self.arms.index(arm)
        S = np.zeros((2 * per_arm, 2 * n + 1))
        for j in range(per_arm):
            S[j, i * per_arm + j] = 1.0
            S[per_arm + j, n + i * per_arm + j] = 1.0
        return S

    def _x(self, context: Context) -> np.ndarray:
        return context.get_discrete_state(self._state).value()

    def Update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = self._x(context).copy()
        n = self._n
        step = int(x[-1])
        if step % self._ratio == 0:
            x[n : 2 * n] = self._ydot.Eval(context)
        x[:n] += self._h * x[n : 2 * n]
        x[-1] = step + 1
        discrete_state.set_value(self._state, x)


def add_joint_controller(
    builder: DiagramBuilder,
    name: str,
    control_plant: MultibodyPlant,
    gains: JointGains,
    time_step_s: float,
    desired_state,
    arm_state,
    torque_input,
) -> None:
    """One arm's joint controller, all in Drake's C++ systems: the acceleration
    ``a = kp e + kd e_dot + ki z`` [rad/s^2] (``e = q_ref - q``, ``z`` its integral stepped with the plant:
    ``DiscreteTimeIntegrator``; Drake's ``InverseDynamicsController`` would hold it as a continuous state
    and make the simulator integrate between the plant's steps) into Drake's ``InverseDynamics`` on
    ``control_plant``: ``tau = M(q) a + C(q, v) v - tau_g(q)`` [N m], which the plant clamps at the effort
    limits. ``desired_state``, ``arm_state``: output ports ``[q; v]`` (2n); ``torque_input``: the arm's
    actuation input port."""
    n = control_plant.num_velocities()
    I = np.eye(2 * n)
    states = builder.AddNamedSystem(f"{name}_states", Multiplexer([2 * n, 2 * n]))
    error = builder.AddNamedSystem(f"{name}_error", MatrixGain(np.hstack([I, -I])))
    integral = builder.AddNamedSystem(f"{name}_integral", DiscreteTimeIntegrator(2 * n, time_step_s))
    signals = builder.AddNamedSystem(f"{name}_pid_signals", Multiplexer([2 * n, 2 * n]))
    K = np.zeros((n, 4 * n))
    K[:, :n] = gains.kp_1_s2 * np.eye(n)
    K[:, n : 2 * n] = gains.kd_1_s * np.eye(n)
    K[:, 2 * n : 3 * n] = gains.ki_1_s3 * np.eye(n)
    pid = builder.AddNamedSystem(f"{name}_pid", MatrixGain(K))
    inverse_dynamics = builder.AddNamedSystem(f"{name}_inverse_dynamics", InverseDynamics(control_plant))
    builder.Connect(desired_state, states.get_input_port(0))
    builder.Connect(arm_state, states.get_input_port(1))
    builder.Connect(states.get_output_port(0), error.get_input_port())
    builder.Connect(error.get_output_port(), integral.get_input_port())
    builder.Connect(error.get_output_port(), signals.get_input_port(0))
    builder.Connect(integral.get_output_port(), signals.get_input_port(1))
    builder.Connect(signals.get_output_port(0), pid.get_input_port())
    builder.Connect(pid.get_output_port(), inverse_dynamics.get_input_port_desired_acceleration())
    builder.Connect(arm_state, inverse_dynamics.get_input_port_estimated_state())
    builder.Connect(inverse_dynamics.get_output_port_generalized_force(), torque_input)
