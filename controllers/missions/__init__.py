"""The three missions as configurations of the task library: hierarchies, actions and plans."""
