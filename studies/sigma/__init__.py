"""How far to trust sigma: against its own choices (``study=sensitivity``), beside
simpler measures on processes of known distance (``study=measures``), and how often
validate's two-sample test errs and what it sees (``study=calibration``, on the pools of
``pools``; its docs tables from ``calibration_page``)."""
