"""The paper's reduced model simulated exactly: closed-form flows, guard location, the event loop,
the output grid, ReducedPlant.
"""
