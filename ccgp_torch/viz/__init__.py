"""Pictures of runs: rerun recordings and matplotlib figures (imported by stages only)."""
