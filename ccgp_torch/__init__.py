"""ccgp_torch: chance-constrained motion planning with GP models of distance-to-collision."""

__version__ = "0.1.0"
