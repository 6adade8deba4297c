"""Figures: planning (Fig. 1-3, 5, 8, 9) and tracking (Fig. 10-13)."""
