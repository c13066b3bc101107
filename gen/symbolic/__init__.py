"""The symbolic model: CasADi kinematics and dynamics, the kernels built from them, the C printer."""
