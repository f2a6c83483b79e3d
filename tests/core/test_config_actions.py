"""Config dataclasses, seeding and action sets."""
import ast
import dataclasses
import inspect

import numpy as np
import pytest
import torch

from intuphys_agent.core import AgentConfig, ExperimentConfig, action_set, seed_everything
from intuphys_agent.core.actions import normalized_actions


def test_from_dict_nested_and_dotted_round_trip():
    cfg = AgentConfig.from_dict({"scene": "six_objects", "dqn.lr": 0.003, "predictor": {"hidden": 32}})
    assert cfg.dqn.lr == 0.003 and cfg.predictor.hidden == 32 and cfg.scene == "six_objects"
    again = AgentConfig.from_dict(cfg.to_dict())
    assert again == cfg
    exp = ExperimentConfig.from_dict({"agent.dqn.gamma": 0.5, "max_interactions": 10})
    assert exp.agent.dqn.gamma == 0.5


@pytest.mark.parametrize("bad, word", [({"dqn.gamma": 1.5}, "gamma"), ({"dqn.normalize": "rows"}, "normalize"),
                                       ({"action_set": "12"}, "action_set"), ({"predictor.hidden": 0}, "hidden"),
                                       ({"typo_field": 1}, "unknown field"), ({"motivator.phi": "exp"}, "phi")])
def test_validate_names_the_field(bad, word):
    with pytest.raises(ValueError, match=word):
        AgentConfig.from_dict(bad)


def test_a_config_written_before_a_field_left_loads_if_it_held_what_the_code_now_does():
    """Checkpoints store their config: one saved before a field left AgentConfig (issue 39) loads when the
    field holds the one value the code now always has, and is refused, naming the field, otherwise."""
    old = AgentConfig().to_dict()
    old["features"] = {"position_scale": 0.05, "velocity_scale": 3.0, "displacement_scale": 0.2,
                       "radius_scale": 0.1, "mass_scale": 1.0, "force_scale": 400.0}
    old["motivator"].update(clip=True, eps=1e-8)
    old.update(train_threads=1, act_threads=1, flush_denormal=True)
    old["dqn"]["gradient"] = "autograd"  # the same bits as the written one
    old.update(train_overlap=False, overlap_worker="thread")  # no worker: its kind meant nothing
    old["predictor"].update(augment="none", input_noise=0.0)
    assert AgentConfig.from_dict(old) == AgentConfig()
    for bad, field in (({"features": {**old["features"], "position_scale": 0.1}}, "features"),
                       ({"features.mass_scale": 2.0}, "features"), ({"features": {"typo": 1.0}}, "features"),
                       ({"motivator.clip": False}, "clip"), ({"motivator.clip": 1}, "clip"),
                       ({"motivator.eps": 1e-3}, "eps"), ({"train_threads": 2}, "train_threads"),
                       ({"act_threads": True}, "act_threads"), ({"flush_denormal": False}, "flush_denormal"),
                       ({"dqn.gradient": "numeric"}, "gradient"), ({"train_overlap": True}, "train_overlap"),
                       ({"predictor.augment": "rotate"}, "augment"), ({"predictor.input_noise": 0.05}, "input_noise")):
        with pytest.raises(ValueError, match=f"'{field}' = .* no longer a config field"):
            AgentConfig.from_dict(bad)
    with pytest.raises(ValueError, match="unknown field"):
        AgentConfig.from_dict({"featurez": {}})


def test_parse_overrides_reads_values_as_a_ros_parameter_and_checks_them():
    """The one KEY=VALUE parser (every --set): YAML values coerced to the field's type, checked by AgentConfig."""
    from intuphys_agent.core.config import parse_overrides

    got = parse_overrides(["predictor.reach=1", "action_set=75", "dqn.lr=1e-4", "seed=3", "predictor.frame='pair'"])
    assert got == {"predictor.reach": 1.0, "action_set": "75", "dqn.lr": 1e-4, "seed": 3, "predictor.frame": "pair"}
    assert isinstance(got["predictor.reach"], float) and isinstance(got["dqn.lr"], float)
    assert parse_overrides(["predictor.hidden=32"], only="predictor.") == {"predictor.hidden": 32}
    assert parse_overrides([]) == {}


@pytest.mark.parametrize("items, only, says", [
    (["dqn.lr"], "", "--set 'dqn.lr': expected KEY=VALUE"),
    (["=3"], "", "expected KEY=VALUE"),
    (["dqn.lrr=0.1"], "", "no AgentConfig field 'dqn.lrr'"),
    (["dqn=0.1"], "", "no AgentConfig field 'dqn'"),
    (["dqn.lr=-1"], "", "DQNConfig.lr must be"),
    (["dqn.lr=[1"], "", "not YAML"),
    (["seed=true"], "", "seed"),
    (["dqn.lr=0.1"], "predictor.", "expected predictor.KEY=VALUE"),
    (["predictor.reach=0.2", "predictor.prior=none"], "", "needs prior 'free_flight'"),
])
def test_parse_overrides_refuses_in_one_line_naming_the_item(items, only, says):
    from intuphys_agent.core.config import parse_overrides

    with pytest.raises(ValueError) as e:
        parse_overrides(items, only=only)
    assert says in str(e.value) and "\n" not in str(e.value) and items[-1] in str(e.value)


def test_every_set_option_uses_the_one_parser():
    """No second KEY=VALUE parser: each script that takes --set hands it to core.config.parse_overrides."""
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[2]
    takers = [p for d in ("benchmarks", "scripts", "ros_ws/src") for p in (root / d).rglob("*.py")
              if ('"--set"' in p.read_text() or '"--offline-set"' in p.read_text()) and p.name != "config.py"]
    assert len(takers) >= 7, takers
    for p in takers:
        text = p.read_text()
        assert "parse_overrides" in text or "predictor_overrides" in text, p
        assert 'partition("=")' not in text and 'split("=", 1)' not in text, p


def _field_docstrings(tree):
    """{class name: {field: docstring or None}} of every class in an ast Module: a field is an
    annotated assignment of the class body, its docstring the string expression right after it."""
    out = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            body, fields = node.body, {}
            for k, stmt in enumerate(body):
                if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
                    nxt = body[k + 1] if k + 1 < len(body) else None
                    doc = (nxt.value.value if isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                           and isinstance(nxt.value.value, str) else None)
                    fields[stmt.target.id] = doc
            out[node.name] = fields
    return out


def test_the_product_config_holds_at_most_50_fields():
    """Each leaf of AgentConfig is a ROS parameter of the learner nodes (issue 39: 66 of them, 22 set by nothing
    but a benchmark or a test). A field stays if a default path, a preset or a documented command uses it, or
    its docstring says why it earns its place; a study's own knob stays with the study."""
    from intuphys_agent.nodes.parameters import flatten

    fields = flatten(AgentConfig())
    assert len(fields) <= 50, f"{len(fields)} AgentConfig fields: {sorted(fields)}"


def test_every_field_has_a_docstring():
    """Each config dataclass's own fields, read per class from the source, each with its docstring."""
    import intuphys_agent.core.config as c
    docs = _field_docstrings(ast.parse(inspect.getsource(c)))
    classes = [cls for _, cls in inspect.getmembers(c, inspect.isclass)
               if dataclasses.is_dataclass(cls) and cls.__module__ == c.__name__]
    assert len(classes) >= 6, [cls.__name__ for cls in classes]  # Predictor, DQN, ... Experiment
    for cls in classes:
        assert cls.__name__ in docs, f"{cls.__name__} is not defined at the top level of config.py"
        fields = [f.name for f in dataclasses.fields(cls)]
        assert list(docs[cls.__name__]) == fields, f"{cls.__name__}: source fields differ from the dataclass's"
        for name in fields:
            doc = docs[cls.__name__][name]
            assert doc and doc.strip(), f"{cls.__name__}.{name} has no docstring"


def test_field_docstring_check_reads_each_class_on_its_own():
    tree = ast.parse('''
class A:
    x: int = 1
    """A's x."""
class B:
    x: int = 1
    y: int = 2
    """B's y."""
''')
    assert _field_docstrings(tree) == {"A": {"x": "A's x."}, "B": {"x": None, "y": "B's y."}}


def test_seed_everything_repeats_numpy_and_torch():
    g1 = seed_everything(3)
    a = (g1.random(3), np.random.rand(2), torch.rand(2))
    g2 = seed_everything(3)
    b = (g2.random(3), np.random.rand(2), torch.rand(2))
    for x, y in zip(a, b):
        assert np.array_equal(np.asarray(x), np.asarray(y))


def test_action_sets():
    a27, a75, a9 = (normalized_actions(k) for k in ("27", 75, "9"))
    assert a27.shape == (27, 3) and a75.shape == (75, 3) and a9.shape == (9, 3)
    assert set(a27[:, 2]) == {0.0, 0.75, 1.0} and set(a27[:, 0]) == {-1.0, 0.0, 1.0}
    assert set(a75[:, 0]) == {-1.0, -0.5, 0.0, 0.5, 1.0} and set(a9[:, 2]) == {0.0}
    assert len({tuple(r) for r in a75}) == 75
    assert np.array_equal(action_set("27", 400.0), a27 * 400.0)
    with pytest.raises(ValueError, match="unknown action set"):
        normalized_actions("10")
