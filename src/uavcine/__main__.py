"""``python -m uavcine``: the same entry point as the ``uavcine`` command."""

from uavcine.cli import main

main()
