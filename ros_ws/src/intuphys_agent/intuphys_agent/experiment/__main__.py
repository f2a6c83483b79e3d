"""`python -m intuphys_agent.experiment`: the same as `ros2 run intuphys_agent experiment`."""
import sys

from intuphys_agent.experiment.cli import main

sys.exit(main())
