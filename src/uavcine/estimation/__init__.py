"""Layer 2, estimation: the only place the velocity deviation q_t and the next-position prediction
are made (the paper's readings, polynomial fits, Kalman filters), and the failure probability of a
predicted Gaussian. Imports :mod:`uavcine.model` and :mod:`uavcine.util`."""
