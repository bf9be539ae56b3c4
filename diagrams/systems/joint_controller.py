"""The arms' joint control in the dynamic cell: the TPIK command held and integrated into ``q_ref``, and
per arm Drake's inverse-dynamics controller tracking ``[q_ref; qdot_ref]`` at the plant's rate."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import Context, DiagramBuilder, DiscreteValues, LeafSystem


@dataclass(frozen=True)
class JointGains:
    """Gains of the inverse-dynamics PID, the same on every joint: the controller cancels the model's
    inertia, so each joint's error obeys ``e''' + kd e'' + kp e' + ki e = 0`` (a disturbance torque
    enters divided by the joint's inertia). The defaults place the three poles at -40 rad/s
    (``(s + w)^3``: ``kd = 3 w``, ``kp = 3 w^2``, ``ki = w^3``): a 40 rad/s (6.4 Hz) bandwidth, a step of
    ``q_ref`` settled to 1 % in 0.21 s (``(1 + x + x^2/2) e^-x = 0.01`` at ``x = w t = 8.4``), ``w h`` = 0.1
    at the 2.5 ms plant step. At 1 ms, 20 rad/s left 4.95e-3 rad of error in ex2_dynamic (the TPIK's first
    command is a 0.47 rad/s step of joint 6 from rest), 40 rad/s 2.2e-3 rad."""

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
    desired_state,
    arm_state,
    torque_input,
) -> InverseDynamicsController:
    """One arm's joint controller: Drake's ``InverseDynamicsController`` on ``control_plant``,
    ``tau = M(q) (kp e + kd e_dot + ki z) + C(q, v) v - tau_g(q)`` [N m] with ``e = q_ref - q`` and ``z``
    its integral (a continuous state; the plant's state is constant between its steps, so the
    simulator integrates it exactly), which the plant clamps at the effort limits.
    ``desired_state``, ``arm_state``: output ports ``[q; v]`` (2n); ``torque_input``: the arm's
    actuation input port."""
    n = control_plant.num_velocities()
    controller = builder.AddNamedSystem(
        name,
        InverseDynamicsController(
            control_plant,
            kp=np.full(n, gains.kp_1_s2),
            ki=np.full(n, gains.ki_1_s3),
            kd=np.full(n, gains.kd_1_s),
            has_reference_acceleration=False,
        ),
    )
    builder.Connect(desired_state, controller.get_input_port_desired_state())
    builder.Connect(arm_state, controller.get_input_port_estimated_state())
    builder.Connect(controller.get_output_port_control(), torque_input)
    return controller
