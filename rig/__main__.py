"""``python -m goniorig`` runs the ``rig`` command."""

from goniorig.cli import main

main()
