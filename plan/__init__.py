"""The planning stage: `python -m plan CONFIG --checkpoint DIR --out DIR` (same as `ccgp plan`)."""
