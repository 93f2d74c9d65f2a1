"""Layer 4, control: hover trim, linearisation, the controller designs and their runtime, the
position loop and the flight-identified R-50. Imports `physics`, `plants` and `conditions`.
"""
