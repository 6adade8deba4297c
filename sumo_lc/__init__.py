"""sumo_lc: lane-change collision avoidance with cubic 3-D Bezier planning (Chen et al. 2019),
MPC tracking and SUMO co-simulation."""

__version__ = "0.1.0"
