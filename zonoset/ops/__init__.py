"""Free functions on sets: the real API, re-exported from :mod:`zonoset`."""
