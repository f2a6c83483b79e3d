"""The run folder's summary.json and report.md: what no agent_status told is null with a reason, not 0."""
import json
from types import SimpleNamespace

import pytest

from intuphys_agent.experiment import parse_args, write_outputs

MEASURED = ("interactions", "action_coverage", "triples_tried", "full_coverage_at", "final_mean_loss")


def status(n, coverage=0.5, loss=0.02, full_at=0):
    """An AgentStatus-like object of a 3-object / 27-action run."""
    return SimpleNamespace(interactions=n, action_coverage=coverage, triples_tried=coverage, mean_loss=loss,
                           mean_reward=0.5, full_coverage_at=full_at, num_objects=3, num_actions=27)


def write(tmp_path, statuses, argv=()):
    run_dir = tmp_path / "run"
    run_dir.mkdir(exist_ok=True)
    args = parse_args(["--runs-dir", str(tmp_path), *argv])
    monitor = SimpleNamespace(status=[(100.0 + k, s) for k, s in enumerate(statuses)], losses=[])
    summary = write_outputs(run_dir, args, monitor, 1.0, "stopped")
    on_disk = json.loads((run_dir / "summary.json").read_text())
    assert on_disk == summary
    return summary, (run_dir / "summary.json").read_text(), (run_dir / "report.md").read_text()


def test_no_agent_status_gives_null_with_a_reason_not_zero(tmp_path):
    summary, text, report = write(tmp_path, [])
    for key in MEASURED:
        assert summary[key] is None, key
        assert f'"{key}": null' in text
        assert "no agent_status arrived" in summary[f"{key}_reason"], key
    assert summary["interactions_per_second"] is None and "0 agent_status" in summary["interactions_per_second_reason"]
    assert summary["ratio_to_K"] is None
    assert summary["lower_bound_K"] == 3 * 2 * 27  # the scene asked for, not 0
    assert "final mean prediction loss (last window): n/a (no agent_status arrived" in report
    assert "after n/a (no agent_status arrived" in report and "0.00000" not in report


def test_measured_values_have_no_reason(tmp_path):
    summary, _, report = write(tmp_path, [status(10, 0.25, 0.04), status(20, 1.0, 0.03, full_at=20)])
    assert summary["interactions"] == 20 and summary["final_mean_loss"] == pytest.approx(0.03)
    assert summary["action_coverage"] == 1.0 and summary["full_coverage_at"] == 20
    assert summary["lower_bound_K"] == 162 and summary["ratio_to_K"] == pytest.approx(20 / 162)
    assert summary["interactions_per_second"] == pytest.approx(10.0)
    assert not [k for k in summary if k.endswith("_reason")]
    assert "full action coverage after **20** interactions" in report and "0.03000" in report


@pytest.mark.filterwarnings("ignore:Data has no positive values")  # loss.png's log scale of a 0 loss
def test_a_measured_zero_stays_zero(tmp_path):
    """0 that an agent_status reported (coverage 0, loss 0) is a number, not 'no data'; its 0 for full
    coverage means "not reached", and the summary says that instead of a count."""
    summary, _, report = write(tmp_path, [status(1, 0.0, 0.0)])
    assert summary["interactions"] == 1 and summary["action_coverage"] == 0.0
    assert summary["final_mean_loss"] == 0.0
    # not reached: no count (a 0 read as one would be a run that covered at once), and a reason
    assert summary["full_coverage_at"] is None and summary["ratio_to_K"] is None
    assert summary["full_coverage_at_reason"] == "full action coverage not reached in the 1 interactions of this run"
    assert set(k for k in summary if k.endswith("_reason")) == {"interactions_per_second_reason",
                                                                  "full_coverage_at_reason"}
    assert "action coverage 0.0% (not full) after 1 interactions" in report
