"""The 3D view: a viser server in the API process that draws jobs from their scene frames."""
