"""What every plant speaks: the plant protocol and its capabilities, hybrid trajectories on (t, j),
the sensor pipeline, job budgets and limits.
"""
