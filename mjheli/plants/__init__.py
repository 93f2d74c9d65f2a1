"""Layer 2, the plants: the Newton-Euler reference model and the MuJoCo plant (its rotor callbacks,
its state mapping) that integrate the physics in time, and their registry. Imports `physics`.
"""
