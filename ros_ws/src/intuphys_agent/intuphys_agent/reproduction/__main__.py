"""python -m intuphys_agent.reproduction: the same as scripts/reproduce.py."""
import sys

from intuphys_agent.reproduction.cli import main

sys.exit(main())
