"""The papers' methods on a user's own files: sigma (``study=validate``) and ranking by
forward score (``study=rank``); ``data`` reads and checks the files both take."""
