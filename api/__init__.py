"""The public contract: the study spec (`spec`), the HTTP client (`client`) and the named
views of a study's data (`views`); imports nothing of the project, so a client needs neither
the model nor the service."""
