"""Figures and films, drawn from results: phase portraits, time series, maps, the paper's figures,
the offscreen MuJoCo film.
"""
