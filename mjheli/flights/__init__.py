"""Layer 5, flights: the closed loops that fly a controller on a plant (one flight, a mission in
real conditions, compiled batches), Table 11.5's cases and the record of a flight. Imports the
layers below.
"""
