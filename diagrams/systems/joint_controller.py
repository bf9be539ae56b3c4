"""The arms' joint control in the dynamic cell: the TPIK command held and integrated into ``q_ref``, and
per arm a PID through Drake's inverse dynamics tracking ``[q_ref; qdot_ref]`` at the plant's rate."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Context, DiagramBuilder, DiscreteValues, LeafSystem


@dataclass(frozen=True)
class JointGains:
    """Gains of the inverse-dynamics PID, the same on every joint: the controller cancels the model's
    inertia, so each joint's error obeys ``e''' + kd e'' + kp e' + ki e = 0`` (a disturbance torque
    enters divided by the joint's inertia). The defaults place the three poles at -20 rad/s
    (``(s + w)^3``: ``kd = 3 w``, ``kp = 3 w^2``, ``ki = w^3``): a 20 rad/s (3.2 Hz) bandwidth, a step
    of ``q_ref`` settled to 1 % in 0.42 s, and 0.1 at 5 ms sampling (``w h``)."""

    kp_1_s2: float = 1200.0
    """Position gain [1/s^2] (joint acceleration per rad of error)."""
    ki_1_s3: float = 8000.0
    """Integral gain [1/s^3]: removes the bar's weight, which the controllers' model lacks."""
    kd_1_s: float = 60.0
    """Velocity gain [1/s]."""


class JointReference(LeafSystem):
    """Discrete state ``[q_ref; qdot_ref]`` (n each). Every plant step ``time_step_s``: at each multiple of
    the control period ``control_period_s`` it first latches ``qdot_ref`` from the input ``ydot`` (the
    TPIK's command, evaluated only then), then ``q_ref += time_step_s * qdot_ref``: the reference is the
    exact integral of the command the TPIK sent. Outputs ``q_ref``, ``qdot_ref`` and, per arm,
    ``desired_state_<arm>`` ``[q_ref; qdot_ref]`` of that arm's 7 joints."""

    def __init__(self, q0: np.ndarray, arms: tuple[str, ...], time_step_s: float, control_period_s: float):
        super().__init__()
        q0 = np.asarray(q0, dtype=float)
        n = q0.size
        ratio = control_period_s / time_step_s
        if not (time_step_s > 0.0 and abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1):
            raise ValueError(
                f"the plant step {time_step_s} s must be > 0 and divide the control period {control_period_s} s"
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
        per_arm = n // len(arms)
        for i, arm in enumerate(arms):
            idx = np.arange(i * per_arm, (i + 1) * per_arm)
            self.DeclareVectorOutputPort(
                f"desired_state_{arm}",
                2 * per_arm,
                lambda c, o, idx=idx: o.SetFromVector(np.concatenate([self._x(c)[idx], self._x(c)[n + idx]])),
            )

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


class JointPid(LeafSystem):
    """The acceleration the inverse dynamics is asked for, per arm: inputs ``estimated_state`` and
    ``desired_state`` (``[q; v]``, n each); output ``desired_acceleration``
    ``kp e + kd e_dot + ki z`` [rad/s^2] with ``e = q_d - q`` and ``z`` the integral of ``e``, a discrete
    state stepped with the plant (Drake's ``InverseDynamicsController`` holds it as a continuous state,
    which would make the simulator integrate between the plant's steps)."""

    def __init__(self, n: int, gains: JointGains, time_step_s: float):
        super().__init__()
        self._n = n
        self._h = float(time_step_s)
        self._g = gains
        self._x = self.DeclareVectorInputPort("estimated_state", 2 * n)
        self._xd = self.DeclareVectorInputPort("desired_state", 2 * n)
        self._z = self.DeclareDiscreteState(n)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self.Update)
        self.DeclareVectorOutputPort("desired_acceleration", n, self.CalcAcceleration)

    def Update(self, context: Context, discrete_state: DiscreteValues) -> None:
        e = self._xd.Eval(context)[: self._n] - self._x.Eval(context)[: self._n]
        discrete_state.set_value(self._z, context.get_discrete_state(self._z).value() + self._h * e)

    def CalcAcceleration(self, context: Context, output) -> None:
        error = self._xd.Eval(context) - self._x.Eval(context)
        n, g = self._n, self._g
        z = context.get_discrete_state(self._z).value()
        output.SetFromVector(g.kp_1_s2 * error[:n] + g.kd_1_s * error[n:] + g.ki_1_s3 * z)


def add_joint_controller(
    builder: DiagramBuilder, name: str, control_plant: MultibodyPlant, gains: JointGains, time_step_s: float
) -> tuple[JointPid, InverseDynamics]:
    """One arm's joint controller: :class:`JointPid` into Drake's ``InverseDynamics`` on ``control_plant``
    (``tau = M(q) a + C(q, v) v - tau_g(q)`` [N m]); the plant clamps the torque at the effort limits.
    Connect ``pid``'s ``estimated_state`` and the inverse dynamics' to the arm's state, ``pid``'s
    ``desired_state`` to the reference, and the inverse dynamics' ``generalized_force`` to the arm."""
    pid = builder.AddNamedSystem(f"{name}_pid", JointPid(control_plant.num_velocities(), gains, time_step_s))
    inverse_dynamics = builder.AddNamedSystem(f"{name}_inverse_dynamics", InverseDynamics(control_plant))
    builder.Connect(pid.GetOutputPort("desired_acceleration"), inverse_dynamics.get_input_port_desired_acceleration())
    return pid, inverse_dynamics
