"""ddmr_mj: a MuJoCo reproduction of an adaptive-LQR + EKF study of a skid-steer robot.

The package is an ordinary package (not a namespace package), so that a source checkout
and an installed copy are never mixed: ``python -m ddmr_mj.run`` in a checkout reads the
checkout's ``models/``, an installed copy its own package data (:func:`ddmr_mj.robot.model_path`).
"""

__version__ = "0.7.1"
