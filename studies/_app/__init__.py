"""The studies' framework: the registry, config base types, the run of one study, run
folders, the report and summary of a sweep."""
