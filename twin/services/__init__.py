"""Long-lived Zenoh services of the twin."""
