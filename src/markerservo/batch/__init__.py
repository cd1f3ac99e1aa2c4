"""Batches of simulated runs (``markerservo sweep``): a plan of runs over scenes, seeds and
behaviour parameters (``plan``), executed in worker processes or on a Ray cluster
(``backends``), collected into one table with a summary (``table``) and plots (``plots``).

Each run is determined by its ``RunSpec`` (seeded world, seeded sensing), so the table is
the same whichever backend ran it and in whatever order the runs finished; only the
``wall_*`` columns depend on the machine.
"""
