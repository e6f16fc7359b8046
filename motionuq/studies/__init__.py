"""Numerical studies behind the documentation (convergence of the gPC statistics)."""
