"""`python -m intuphys_agent.offline`: the same as `ros2 run intuphys_agent train_offline`."""
import sys

from intuphys_agent.offline.cli import main

sys.exit(main())
