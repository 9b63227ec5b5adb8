"""Worked systems: the hexacopter and the quadrotor studies."""
