"""The robot: its MJCF (or URDF) and naming convention, the robot file's adaptations, its
calibration, the explicit tyre, the ground, perturbed robots, and the gyro's spin
calibration.
"""
