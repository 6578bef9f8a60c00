"""The activation problem (SPEC 5): constant baseline activations that reproduce
inverse-dynamics torques, by direct collocation."""
