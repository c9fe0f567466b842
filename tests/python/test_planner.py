"""The planner spec (armada.PlannerSpec): one home for temperature, homing and the safety
filter's options, as plain data, as a planner, as a label and as command-line flags."""

import argparse
import json
import pickle

import numpy as np
import pytest

import armada
from armada import _core

Options = _core.SafetyFilterOptions


def test_the_filter_options_are_listed_once_in_cpp_and_convert_both_ways():
    fields = Options.fields()
    names = [n for n, _ in fields]
    assert names[0] == "clearance" and len(names) == len(set(names)) == 18
    assert all(len(description) > 20 for _, description in fields)
    defaults = Options.defaults()
    assert list(defaults) == names and defaults["clearance"] == 0.01 and defaults["scales"] == [1.0, 0.5, 0.25]
    for name in names:  # every field is an attribute, documented with its description
        assert getattr(Options(), name) == defaults[name]
        assert getattr(Options, name).__doc__ == dict(fields)[name]
    assert Options.from_dict({"yield_stopped": float("inf")}).yield_stopped == float("inf")
    o = Options.from_dict({"lead": 2, "yield_stopped": "1e-3", "scales": (1, 0.5)})
    assert (o.lead, o.yield_stopped, o.scales) == (2.0, 1e-3, [1.0, 0.5])
    assert Options.from_dict(o.to_dict()) == o and o != Options()
    assert pickle.loads(pickle.dumps(o)) == o and "lead=2.0" in repr(o)
    for bad, match in (({"leed": 1.0}, "unknown safety filter option 'leed'"), ({"lead": "far"}, "lead to be a number"),
                       ({"lead": True}, "lead to be a number"), ({"scales": "1,0.5"}, "scales to be a list"),
                       ({"backend": 1}, "backend to be a string"), ({"lead": -1.0}, "lead >= 0"),
                       ({"scales": [0.5, 1.0]}, "decreasing"), ({"substeps": 1.5}, "substeps to be a whole number"),
                       ({"substeps": -1}, "substeps >= 0"), ({"kp": 2.0}, "kp in"), ({"action_limit": 0.0}, "action_limit")):
        with pytest.raises(ValueError, match=match):
            Options.from_dict(bad)


def test_a_spec_is_plain_data_and_validates_itself(tmp_path):
    spec = armada.PlannerSpec(temperature=2, homing=0.05, safety={"clearance": 0.02, "lead": 2.0})
    assert spec.temperature == 2.0 and isinstance(spec.safety, Options) and spec.safety.lead == 2.0
    data = spec.to_dict()
    assert json.loads(json.dumps(data)) == data and set(data["safety"]) == set(Options.defaults())
    assert armada.PlannerSpec.from_dict(data) == spec and armada.PlannerSpec.from_dict(None) == armada.PlannerSpec()
    assert pickle.loads(pickle.dumps(spec)) == spec
    # replace: whole settings, one filter option, or the filter off.
    assert spec.replace(safety_lead=3.0).safety.lead == 3.0 and spec.replace(safety_lead=3.0).safety.clearance == 0.02
    assert spec.replace(safety=None).safety is None and spec.replace(homing=0).homing == 0.0
    assert armada.PlannerSpec().replace(safety_slide=0.5).safety == Options.from_dict({"slide": 0.5})
    assert spec.safety.lead == 2.0  # replace made copies
    # Files: JSON, YAML, or a record with a "planner" entry.
    (tmp_path / "s.json").write_text(json.dumps(data))
    (tmp_path / "s.yaml").write_text("temperature: 2\nhoming: 0.05\nsafety: {clearance: 0.02, lead: 2}\n")
    (tmp_path / "record.json").write_text(json.dumps({"name": "x", "planner": data}))
    for name in ("s.json", "s.yaml", "record.json"):
        assert armada.PlannerSpec.load(tmp_path / name) == spec
    for bad, match in (({"temperature": -1}, "temperature >= 0"), ({"homing": float("inf")}, "homing >= 0"),
                       ({"homing": "far"}, "homing to be a number"), ({"radius": 1}, "unknown planner settings"),
                       ({"safety": {"lead": -1}}, "lead")):
        with pytest.raises(ValueError, match=match):
            armada.PlannerSpec.from_dict(bad)
    with pytest.raises(ValueError, match="unknown planner setting"):
        spec.replace(safety_leed=1.0)
    with pytest.raises(TypeError):
        armada.PlannerSpec(safety=0.01)


def test_build_assembles_the_planner_and_label_names_it():
    policy = armada.Policy.random(hidden=16, mlp=[16], seed=1, components=3)
    spec = armada.PlannerSpec(temperature=1.5, homing=0.05, safety={"lead": 2.0, "yield_step": 1.0})
    planner = spec.build(policy, seed=4)
    assert isinstance(planner, armada.Shielded) and planner.safety.options == spec.safety
    assert isinstance(planner.planner, armada.Homing) and planner.planner.radius == 0.05
    assert planner.planner.planner is policy and policy.temperature == 1.5
    assert spec.label() == ", sampled at T 1.5, homing within 5 cm + safety filter (1 cm, lead 2, yield_step 1)"
    assert planner.label == "Policy" + spec.label().removeprefix(", sampled at T 1.5")
    assert armada.PlannerSpec().label() == "" and armada.PlannerSpec().build(policy) is policy
    assert policy.temperature == 0  # the empty spec: the likeliest component
    # One filter can be reused (its checkers are kept), if it has the spec's options.
    reused = spec.safety_filter()
    assert spec.build(policy, safety_filter=reused).safety is reused
    with pytest.raises(ValueError, match="spec.s options"):
        spec.build(policy, safety_filter=armada.SafetyFilter(0.02))
    # A temperature samples a mixture head, so it needs one.
    with pytest.raises(ValueError, match="mixture"):
        spec.build(armada.Policy.random(hidden=8, mlp=[8]))
    with pytest.raises(ValueError, match="mixture"):
        spec.build(armada.JacobianBaseline())
    with pytest.raises(TypeError, match="act"):
        armada.PlannerSpec().build(object())
    # The built planner is what the parts give by hand.
    env = armada.VecEnv(num_envs=4, tasks=armada.generate_tasks(4, arms=(3, 3), seed=2), task_order="sequential")
    obs, _ = env.reset(seed=0)
    baseline = armada.PlannerSpec(homing=0.05, safety={"clearance": 0.01}).build(armada.JacobianBaseline())
    by_hand = armada.Shielded(armada.Homing(armada.JacobianBaseline(), 0.05), armada.SafetyFilter(0.01))
    np.testing.assert_array_equal(baseline.act(obs), by_hand.act(obs))


def _parse(argv, base=None):
    parser = argparse.ArgumentParser()
    armada.PlannerSpec.add_arguments(parser)
    return armada.PlannerSpec.from_arguments(parser.parse_args(argv), base)


def test_command_line_flags_are_generated_from_the_fields(tmp_path):
    parser = argparse.ArgumentParser()
    armada.PlannerSpec.add_arguments(parser)
    text = parser.format_help()
    for name, _ in Options.fields():  # one flag per filter option, with its description
        assert f"--safety-{name.replace('_', '-')}" in text
    assert "--temperature" in text and "--homing" in text and "--no-safety" in text
    assert _parse([]) is None  # no flag: the planner as it is
    assert _parse(["--homing", "0.05"]) == armada.PlannerSpec(homing=0.05)
    spec = _parse(["--safety-clearance", "0.02", "--safety-scales", "1,0.5", "--safety-backend", "exact"])
    assert spec.safety == Options.from_dict({"clearance": 0.02, "scales": [1, 0.5], "backend": "exact"})
    shipped = armada.pretrained_spec()
    # Flags change the base (or --spec) field by field.
    assert _parse(["--safety-lead", "0"], shipped) == shipped.replace(safety_lead=0.0)
    assert _parse(["--no-safety"], shipped) == shipped.replace(safety=None)
    assert _parse(["--spec", "none"], shipped) == armada.PlannerSpec()
    assert _parse(["--spec", "ur5", "--temperature", "0"]) == shipped.replace(temperature=0.0)
    (tmp_path / "s.json").write_text(json.dumps(shipped.to_dict()))
    assert _parse(["--spec", str(tmp_path / "s.json")]) == shipped
    with pytest.raises(ValueError, match="--no-safety"):
        _parse(["--no-safety", "--safety-lead", "1"])
    with pytest.raises(FileNotFoundError, match="neither"):
        _parse(["--spec", "no-such-spec"])
    with pytest.raises(ValueError, match="lead"):
        _parse(["--safety-lead", "-1"])


def test_the_cli_evaluates_the_shipped_planner_with_a_flag_changed(tmp_path, capsys):
    from armada import cli
    armada.generate_tasks(4, arms=(2, 2), seed=3).save(str(tmp_path / "t.tasks"))
    common = ["evaluate", "--tasks", str(tmp_path / "t.tasks"), "--quiet", "--threads", "1"]
    assert cli.main(common + ["--out", str(tmp_path / "a"), "--safety-lead", "0"]) == 0
    result = armada.EvaluationResult.load(str(tmp_path / "a"))
    assert result.meta["spec"] == armada.pretrained_spec().replace(safety_lead=0.0).to_dict()
    assert "homing within 5 cm" in result.label and "lead" not in result.label
    assert cli.main(common + ["--out", str(tmp_path / "b"), "--safety-lead", "-1"]) == 2
    assert "lead" in capsys.readouterr().err
