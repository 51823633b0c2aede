"""Calibration: the marker and board fits, the procedure and the calibration file."""
