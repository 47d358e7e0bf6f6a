"""``python -m mmtrack`` runs the CLI."""

import sys

try:
    from mmtrack.cli.app import main
except KeyboardInterrupt:  # Ctrl-C while still importing: same exit as later on
    sys.exit(130)

main()
