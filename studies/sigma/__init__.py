"""How far to trust sigma: against its own choices (``study=sensitivity``) and beside
simpler measures on processes of known distance (``study=measures``)."""
