"""Layer 4, for directors and drones: the plan format, the batch plan checker and the on-line
feasibility monitor. Imports layers 0-3."""
