"""The sensors: encoders, the IMU's gyro and accelerometer with their error models.
"""
