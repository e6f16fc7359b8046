"""Batched planar serial-arm dynamics (paper eq. 1) and fixed-step integration."""
