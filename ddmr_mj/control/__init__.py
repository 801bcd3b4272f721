"""The controllers and what they follow: the low-level integral LQR, the high-level
adaptive LQR, the registry of controllers, the paths.
"""
