"""Calibration and identification of closed chains: from a real robot's data to the model
the exact law needs (docs/identification.md)."""
