"""srs-drake: Hill-type muscles with short-range stiffness as Drake systems."""

__version__ = "0.1.0"
