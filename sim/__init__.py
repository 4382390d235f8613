"""Simulation: world, motions, perturbations, the simulated BNO055 and the gymnasium adapter."""
