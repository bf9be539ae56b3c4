"""Task-priority inverse kinematics (iCAT): solver, activations, tasks, actions; plain numpy."""
