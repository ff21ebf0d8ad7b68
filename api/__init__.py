"""The public contract: study schemas and the HTTP client (arrives with the campaign/service issues)."""
