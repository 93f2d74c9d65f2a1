"""Layer 1, the physics: parameters, the state layout, frames, the rotor, the rigid body and how
the kernels are compiled. Each equation is written here once; imports only `mjheli.errors`.
"""
