"""Layer 1, the paper's model: frames and projection (geometry), the camera, the six motion types,
Eq (1) and its closed forms Eqs (2)-(5) (constraints), shot types and Eq (14) (shots), the rule
Eq (6) with R_max (feasibility), and the trajectory type. Pure functions over numpy arrays;
imports only :mod:`uavcine.util`."""
