"""One router per resource: studies (lifecycle), queries (results), store (the Zarr files
and exports), pages (the browser page and the offline API docs), system (health)."""
