"""Reproduce every table and figure of Choi & Yoon (2019) in one command.

    make reproduce                 # full profile (prints its expected run time first)
    make reproduce ARGS=--quick    # a few minutes
    python scripts/reproduce.py --resume reports/<date>   # go on with a sweep that stopped
    python scripts/reproduce.py --tiny --out /tmp/rep   # test profile (< 1 min)
    python scripts/reproduce.py --ray-address HOST:PORT  # the runs on a Ray cluster (or RAY_ADDRESS)

Writes reports/<date>/ (or --out): REPORT.md, results.json (every number, seeds,
configs, machine, wall time), table1.csv and the PNG figures:

- Table 1: interactions to full action coverage, stationary problem, 3/6/8 objects x
  27/75 actions, several seeds, beside the paper's Table 1 and the baselines
  (uniform random, epsilon-greedy, UCB1, tabular sweep), each also as a ratio to the
  lower bound K = N (N-1) |A|;
- coverage curves per scene (agent and baselines);
- the prediction-error figure: mean 1-frame position/velocity error vs the number of
  focus objects pushed at once (simulator-generated evaluation set, 100 experiments
  per k; the agent trained with one focus object);
- the non-stationary test: 9 xy actions, 51 generated colliding cases, rollout error at
  1, 2, 4, 10, 15, 30, 45 frames and the interpenetration rate of predicted spheres.

The many-seed runs use the no-ROS loop (core.agent.run_loop driving the pybullet
World): the same library the ROS nodes run. The quick and full profiles also run the
real ROS graph once (the installed `experiment` executable) and train_offline on its
recording, to show the graph behaves the same way.

The package, along its seams: `study` (scenes, the paper's numbers, profiles, variants), `jobs` (one
run in a worker, a profile's job list), `executor` (a local process pool, or Ray), `aggregation`,
`figures`, `report` (cells, tables, REPORT.md, render) and `cli`; `provenance` (machine, git).
Nothing in it imports rclpy at module level.
"""
from .aggregation import aggregate, summarize
from .cli import main  # noqa: E402 (cli reads this package's docstring)
from .executor import ExecutorError, PoolExecutor, RayExecutor, make_executor
from .jobs import agent_job, baseline_job, expected_seconds, graph_check, job_key, job_seconds, jobs_of, run_job
from .report import (
                     ABLATION_COLUMNS,
                     DEVIATION_COLUMNS,
                     DEVIATIONS,
                     GEN_COLUMNS,
                     OTHER_COLUMNS,
                     PAPER_SILENCE_COLUMNS,
                     ROLLOUT_COLUMNS,
                     SILENCE_COLUMNS,
                     TABLE1_COLUMNS,
                     U_COLUMNS,
                     ablation_rows,
                     caps_text,
                     cell,
                     deviation_rows,
                     fmt,
                     generalization_rows,
                     markdown_table,
                     ns_rows,
                     other_rows,
                     paper_cell,
                     paper_silence_rows,
                     ratio_cell,
                     render,
                     rollout_rows,
                     seed_text,
                     silence_rows,
                     table1_rows,
                     u_rows,
                     write_report,
)
from .study import (
                     ABLATION,
                     ABLATIONS,
                     CONFIGS,
                     LOOP_KINDS,
                     NS_ALL,
                     NS_KINDS,
                     NS_PAPER_KINDS,
                     NUM_ACTIONS,
                     PAPER_KIND,
                     PAPER_NS,
                     PAPER_OWN_KIND,
                     PAPER_PRED,
                     PAPER_SOURCE,
                     PAPER_TABLE1,
                     PAPER_U,
                     PROFILES,
                     SCENE_LABEL,
                     SCENES,
                     SILENCES,
                     TABLE_KINDS,
                     THREE,
                     U_KINDS,
                     K_of,
                     paper_overrides,
)

__all__ = [n for n in dir() if not n.startswith("_")]
