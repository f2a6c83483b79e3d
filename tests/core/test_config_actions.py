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


def test_every_field_has_a_docstring():
    """Each config dataclass's own fields, read per class from the source, each with its docstring."""
    import intuphys_agent.core.config as c
    docs = _field_docstrings(ast.parse(inspect.getsource(c)))
    classes = [cls for _, cls in inspect.getmembers(c, inspect.isclass)
               if dataclasses.is_dataclass(cls) and cls.__module__ == c.__name__]
    assert len(classes) >= 7, [cls.__name__ for cls in classes]  # Feature, Predictor, DQN, ... Experiment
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
