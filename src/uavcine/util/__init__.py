"""Layer 0, shared by every other layer: argument validation, atomic output files, the one safe
YAML/JSON loader and the one error formatter. Imports nothing else of uavcine."""
