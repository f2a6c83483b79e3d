"""The one-command experiment: the node graph as separate processes, live progress, a run folder.

    make run ARGS="--scene six_objects --actions 75 --seed 3"
    ros2 run intuphys_agent experiment --scene three_objects --max-interactions 2000
    ros2 run intuphys_agent experiment --resume runs/three_objects__27__0__20261214-210000

It starts what `launch/intuphys.launch.py` starts (simulator, predictor,
motivator, actor, recorder), each its own process, or all of them in one process
on one executor with `--composed`; shows interactions, coverage, loss and
interactions per second; stops every process at full coverage, at the cap, on
Ctrl-C or when a node dies (with `--respawn N` it restarts a dead node instead, up
to N times per node, and goes on); and writes `runs/<scene>__<actions>__<seed>__<time>/`:
params.yaml (the ROS parameters used), checkpoints/, the rosbag2/MCAP recording,
metrics.csv, coverage.png, loss.png, report.md and tensorboard/ (`tensorboard --logdir runs`).
With `--foxglove` the foxglove node serves every topic live (the runner prints its address).

With `--role learner` it starts only the predictor, motivator, actor and recorder (and the foxglove
node), with `--role simulators` only the E simulators: one host each, found through a Fast DDS
Discovery Server (README, several hosts). Each side waits for the other as long as it takes, and
both runners follow the run and stop at full coverage or the cap alike.

With `--envs E` (E > 1) it starts E simulators, each its own process in namespace
/env0 .. /env{E-1} (intuphys_sim.plumbing.envs), for one actor, predictor and motivator; only
env0's simulator publishes /clock. A simulator that dies then does not stop the run:
the actor goes on with the others (a death is in summary.json's environments_lost),
and only when every simulator is dead does the run stop. With --respawn a dead one is
restarted instead, continuing its own interaction ids."""
from .cli import fit_offline, main, parse_args  # noqa: F401
from .monitor import (  # noqa: F401
    RECORDER_STATUS,
    Monitor,
    TensorBoardLog,
    progress_line,
    rate,
    recorded_counts,
    unrecorded,
    wait_for_recording,
)
from .outputs import lower_bound_K, offline_fits, plots, report, write_outputs  # noqa: F401
from .supervisor import NODES, RESET_SEED_STRIDE, ROLES, Graph, node_params  # noqa: F401
