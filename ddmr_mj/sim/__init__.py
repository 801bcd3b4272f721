"""The closed loop: a run's configuration, its setup, the plant (one MjData or a batch) and
the loop itself.
"""
