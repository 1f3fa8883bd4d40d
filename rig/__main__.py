"""``python -m rig`` runs the ``rig`` command."""

from rig.cli import main

main()
