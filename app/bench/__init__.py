"""Benchmarks: the paper's evaluation grid run as jobs (`actflex bench grid`) and the service
under load over HTTP (`actflex bench service`)."""
