"""Layer 2, where target motion comes from: track files and their readers (FIT, GPX, CSV), the
ENU frame, cleaning and resampling, sensor noise models and synthetic riders. Imports
:mod:`uavcine.model` and :mod:`uavcine.util`."""
