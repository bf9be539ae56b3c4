"""The LeafSystems of the control loop: kinematics snapshot, TPIK controller, supervisor, integrator."""
