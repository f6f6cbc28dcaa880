"""One run on either plant: resolve (the scenario and the plant's facts into the design, the
controller and the sensor, once), the sampled loop, the summary.
"""
