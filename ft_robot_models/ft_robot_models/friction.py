"""The friction smoothing shared by the plants and the controller's model."""

# Coulomb friction is smoothed, tau = -c tanh(qd / COULOMB_SMOOTHING_RAD_S), so that the right-hand side
# of the dynamics stays continuous for the integrator.
COULOMB_SMOOTHING_RAD_S = 1e-3
