"""The papers' methods on a user's own files: a two-sample test of each set against
the source, with sigma beside it (``study=validate``; its sentence in ``verdict``), and
ranking by forward score (``study=rank``); ``data`` reads and checks the files both
take."""
