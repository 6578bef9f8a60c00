"""Support-surface perturbations of a standing model (SPEC 4)."""
