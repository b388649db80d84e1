"""The body and its physics: the URDF body, its checks and the humanoids' reduction, the push, the
dynamics and their compiled kernels, the joint stops, the foot as a support.
"""
