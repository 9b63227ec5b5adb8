"""zonoset_mpc: tube MPC for linear systems on top of zonoset."""
