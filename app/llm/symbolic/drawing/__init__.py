"""Pieces of the symbolic drawing decoder: instances, vocabulary, text reading, readability."""
