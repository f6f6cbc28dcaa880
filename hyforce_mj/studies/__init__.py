"""Studies over many runs: compare, sweep (Table I), Monte Carlo, no-bounce maps, laws compared,
sliding, sensor limits; the executor (pool, Dask, journal).
"""
