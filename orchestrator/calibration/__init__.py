"""Model updating: calibrate a system's parameters to a measurement, and the calibration's files."""
