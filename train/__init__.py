"""The training stage: `python -m train CONFIG --data DIR --out DIR` (same as `ccgp train`)."""
