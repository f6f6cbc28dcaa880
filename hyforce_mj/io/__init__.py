"""Results on disk: atomic files, output folders that never touch a user's files, the run folder's
data files, study tables, provenance. No plotting.
"""
