"""Spatial serial robots from URDF (Pinocchio) behind the model interface."""
