"""Sensing from raw sensor data: a laser scan into new blocked cells and moving obstacles."""
