"""Studies of many robots: the Monte Carlo and its executors, the figures (metrics,
consistency), the study runner, Sobol indices, UMBmark, the step response, the
calibration command and the paper's figures.
"""
