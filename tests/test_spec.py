"""TaskSpec: JSON round trip and every way a spec can be unplayable."""

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hhrc_suite.tasks import COLOR_NAMES, H1Profile, TaskDistribution, TaskSpec, TaskSpecError

EXAMPLE = {
    "name": "two-towers",
    "blocks": {"red": 3, "blue": 2, "green": 2, "yellow": 1},
    "subgoals": [
        {"name": "base", "needs": [{"colors": ["red"], "count": 2}]},
        {"name": "left", "needs": [{"colors": ["blue", "green"], "count": 2}]},
        {"name": "top", "needs": [{"colors": ["yellow", "red"], "count": 1}]},
    ],
    "order": ["base", "left", "top"],
    "horizon": 40,
}


def write(tmp_path, data, name="spec.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def test_example_round_trips_exactly(tmp_path):
    spec = TaskSpec.from_file(write(tmp_path, EXAMPLE))
    assert spec.h1 is None
    assert spec.min_steps == 5
    out = tmp_path / "out.json"
    spec.to_file(out)
    assert json.loads(out.read_text()) == EXAMPLE
    with_h1 = spec.with_h1(H1Profile(0.05, 0.3))
    with_h1.to_file(out)
    again = TaskSpec.from_file(out)
    assert again == with_h1 and again.h1 == H1Profile(0.05, 0.3)


def mutated(**changes):
    data = json.loads(json.dumps(EXAMPLE))
    for key, value in changes.items():
        if value is KeyError:
            del data[key]
        else:
            data[key] = value
    return data


@pytest.mark.parametrize(
    "data, field, words",
    [
        (mutated(blocks={"red": 3, "blue": 2, "green": 2, "magenta": 1}), "blocks.magenta", "unknown color"),
        (mutated(blocks={"red": 3, "blue": 2, "green": 2, "yellow": 0}), "blocks.yellow", ">= 1"),
        (mutated(order=["base", "left"]), "order", "permutation"),
        (mutated(order=["base", "left", "left"]), "order", "repeated"),
        (mutated(order=["base", "left", "roof"]), "order", "unknown"),
        (mutated(horizon=4), "horizon", "theoretical minimum of 5"),
        (mutated(horizon="40"), "horizon", "integer"),
        (mutated(horizon=KeyError), "horizon", "missing"),
        (mutated(name=7), "name", "string"),
        (mutated(blocks={"red": 1, "blue": 2, "green": 2, "yellow": 1}), "blocks", "cannot satisfy"),
        (mutated(blocks=[1, 2]), "blocks", "object"),
        (mutated(h1={"drop_repeat": 1.5, "drop_switch": 0.1}), "h1.drop_repeat", "[0, 1)"),
        (mutated(h1={"drop_repeat": 0.1}), "h1.drop_switch", "missing"),
        (mutated(colour=1), "colour", "unknown field"),
    ],
)
def test_unplayable_specs_name_the_field(tmp_path, data, field, words):
    with pytest.raises(TaskSpecError) as err:
        TaskSpec.from_file(write(tmp_path, data))
    assert str(err.value).startswith(field), str(err.value)
    assert words in str(err.value)


def test_duplicate_names_and_bad_counts(tmp_path):
    data = mutated()
    data["subgoals"][1]["name"] = "base"
    data["order"] = ["base", "base", "top"]
    with pytest.raises(TaskSpecError, match=r"subgoals\[1\].name: duplicate"):
        TaskSpec.from_file(write(tmp_path, data))
    data = mutated()
    data["subgoals"][0]["needs"][0]["count"] = 0
    with pytest.raises(TaskSpecError, match=r"subgoals\[0\].needs\[0\].count"):
        TaskSpec.from_file(write(tmp_path, data))
    data = mutated()
    data["subgoals"][0]["needs"][0]["count"] = True
    with pytest.raises(TaskSpecError, match=r"subgoals\[0\].needs\[0\].count"):
        TaskSpec.from_file(write(tmp_path, data))


def test_files_that_are_not_json(tmp_path):
    with pytest.raises(TaskSpecError, match="^file: not valid JSON"):
        TaskSpec.from_file(write(tmp_path, "{not json"))
    binary = tmp_path / "b.json"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(TaskSpecError, match="^file:"):
        TaskSpec.from_file(binary)
    with pytest.raises(TaskSpecError, match="^file: cannot read"):
        TaskSpec.from_file(tmp_path / "missing.json")
    with pytest.raises(TaskSpecError, match="^spec: expected a JSON object"):
        TaskSpec.from_file(write(tmp_path, "[1, 2]"))


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 50) | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=20,
)


@settings(max_examples=300, deadline=None)
@given(json_values)
def test_no_other_exception_escapes_for_arbitrary_json(tmp_path_factory, value):
    path = tmp_path_factory.mktemp("h") / "x.json"
    path.write_text(json.dumps(value))
    with pytest.raises(TaskSpecError):
        TaskSpec.from_file(path)


@st.composite
def perturbed_example(draw):
    """The example with one field replaced by an arbitrary JSON value."""
    data = json.loads(json.dumps(EXAMPLE))
    where = draw(st.sampled_from(["name", "blocks", "subgoals", "order", "horizon", "h1", "need", "color"]))
    value = draw(json_values)
    if where == "need":
        data["subgoals"][draw(st.integers(0, 2))]["needs"][0][draw(st.sampled_from(["colors", "count"]))] = value
    elif where == "color":
        data["subgoals"][1]["needs"][0]["colors"][0] = value
    else:
        data[where] = value
    return data


@settings(max_examples=300, deadline=None)
@given(perturbed_example())
def test_perturbed_specs_load_or_raise_value_error(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("p") / "x.json"
    path.write_text(json.dumps(data))
    try:
        spec = TaskSpec.from_file(path)
    except TaskSpecError as err:
        assert str(err).split(":")[0], "the message names a field"
    else:
        assert spec.to_dict()["name"] == data["name"]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_sampled_tasks_round_trip(tmp_path_factory, seed):
    import numpy as np

    spec = TaskDistribution.default().sample(np.random.default_rng(seed))
    path = tmp_path_factory.mktemp("r") / "t.json"
    spec.to_file(path)
    assert TaskSpec.from_file(path) == spec
    assert set(spec.blocks) <= set(COLOR_NAMES)
