"""Layer 3, what a flight meets beyond the report's assumptions: wind, Dryden turbulence, servos and
sensors with their errors. Imports `physics`.
"""
