"""Table 2's ablation presets (configs/train/paper-*.yaml): each is the paper preset with the one
change the paper describes, and each change does what it says to the rewards, the observation,
the demonstrations or the updates."""

import json

import numpy as np
import pytest

import armada
from armada.tasks import TaskSet

learn = pytest.importorskip("armada._learn", reason="armada._learn not built (libtorch-dev not installed)")
from armada.train import TrainConfig, train  # noqa: E402

# The changes of each ablation from the paper preset, as the presets' comments document them.
CHANGES = {
    "paper-no-expert": {"expert_on_failure": False},
    "paper-selfish": {"env_set": {"reach_reward": 0.1, "collision_penalty": -0.05, "team_reward": 0.0}},
    "paper-individualistic": {"env_set": {"observation_radius": 0.0}},
    "paper-bc": {"demo_buffer": 1_000_000, "prefill_demonstrations": 12_000, "bc_updates": 190_000, "total_updates": 0,
                 "checkpoint_demonstrations": False},
}
# A run of a few seconds (as test_train's), without a warm start.
TINY = dict(arms=[1, 1], num_envs=8, hidden=16, actor_widths=[16, 12], critic_widths=[16], batch=32, replay=5000,
            warmup=200, total_updates=30, log_every=5, checkpoint_every=10, eval_every=0, eval_tasks=4,
            torch_threads=1, expert_batch=4)


def _changes(name: str) -> dict:
    paper, preset = TrainConfig.from_yaml("paper").to_dict(), TrainConfig.from_yaml(name).to_dict()
    return {k: v for k, v in preset.items() if v != paper[k]}


@pytest.mark.parametrize("name", sorted(CHANGES))
def test_each_ablation_is_the_paper_preset_with_its_one_change(name):
    changed = _changes(name)
    if name == "paper-bc":  # the BC learning rate is the paper's actor rate (bc_lr 0 means that too)
        assert changed.pop("bc_lr") == TrainConfig.from_yaml("paper").actor_lr
    assert changed == CHANGES[name]


def test_fig8_is_the_fast_preset_with_its_sac_cut_off_from_the_expert(tmp_path):
    fast, preset = TrainConfig.from_yaml("fast").to_dict(), TrainConfig.from_yaml("fast-no-expert").to_dict()
    changed = {k: v for k, v in preset.items() if v != fast[k]}
    # The same warm start (prefilled demonstrations, cloning, DAgger); SAC without the expert.
    assert changed == {"expert_on_failure": False, "demo_fraction": 0.0, "bc_weight": 0.0}
    assert preset["prefill_demonstrations"] > 0 and preset["bc_updates"] > 0
    # A tiny run: the warm start's demonstrations are the only ones the expert plans.
    tiny = {**TINY, "eval_tasks": 0, "demo_buffer": 5000, "prefill_demonstrations": 20, "bc_updates": 20,
            "bc_dagger_rounds": 0, "critic_warmup_updates": 5, "arms": [1, 2]}
    r = train(TrainConfig.from_yaml("fast-no-expert").replace(**tiny), out=tmp_path / "run", progress=False)
    assert r["updates"] == 30 and r["bc_steps"] == 20 and r["episodes"] > 0
    assert r["expert_planned"] == 20


def _one_task(arms: int, at_goal: list) -> TaskSet:
    """A task of ``arms`` arms whose arms in ``at_goal`` start at their goals, the others at their
    starts, and that starts free of collision."""
    ts = armada.generate_tasks(20, arms=(arms, arms), seed=77, threads=1)
    for i in range(len(ts)):
        task = ts[i:i + 1]
        start = task.start.copy()
        start[at_goal] = task.goal[at_goal]
        task = TaskSet(task.arm_counts, task.speed, task.difficulty, task.base_poses, start, task.goal,
                       task.goal_end, task.target_poses, task.dynamic)
        env = armada.MultiArmEnv(tasks=task, config="default")
        _, info = env.reset(seed=0)
        if not info["collided"].any():
            return task
    raise AssertionError("no task among 20 starts free of collision with those arms at their goals")


def _arm_rewards(preset: str, task: TaskSet):
    """The per-arm rewards and the termination of one step with zero actions in the preset's
    training env at the final tolerances (2 cm / 0.1 rad, curriculum off)."""
    config = TrainConfig.from_yaml(preset).env_config()
    curriculum = config.curriculum
    curriculum.enabled = False
    config.curriculum = curriculum
    env = armada.MultiArmEnv(tasks=task, config=config)
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    return info["arm_rewards"][:task.arm_counts[0]], terminated


def test_the_selfish_reward_pays_each_arm_at_its_target_and_no_team_reward():
    # Arm 0 at its target, arm 1 not: 12 substeps of reach reward for arm 0 only.
    task = _one_task(2, [0])
    paper, done = _arm_rewards("paper", task)
    assert not done and paper == pytest.approx([12 * 0.01, 0.0])
    selfish, done = _arm_rewards("paper-selfish", task)
    assert not done and selfish == pytest.approx([12 * 0.1, 0.0])
    # Both at their targets: the episode ends at the first substep; the paper's team reward of 1
    # goes to every arm, the selfish reward has none.
    task = _one_task(2, [0, 1])
    paper, done = _arm_rewards("paper", task)
    assert done and paper == pytest.approx([1.01, 1.01])
    selfish, done = _arm_rewards("paper-selfish", task)
    assert done and selfish == pytest.approx([0.1, 0.1])


def test_the_individualistic_observation_holds_the_arm_alone():
    tasks = armada.generate_tasks(8, arms=(4, 4), seed=5, threads=1)
    lengths = {}
    for preset in ("paper", "paper-individualistic"):
        config = TrainConfig.from_yaml(preset)
        for name, env_config in (("train", config.env_config()), ("eval", config.eval_env_config())):
            env = armada.VecEnv(num_envs=8, tasks=tasks, config=env_config)
            obs, _ = env.reset(seed=0)
            lengths[preset, name] = obs["length"]
            seq = obs["sequence"]
            # Each arm's own element is last; the slots after the sequence are zero.
            assert not seq[:, :, 1:][np.arange(seq.shape[2] - 1)[None, None, :] >= obs["length"][..., None] - 1].any()
    assert (lengths["paper-individualistic", "train"] == 1).all() and (lengths["paper-individualistic", "eval"] == 1).all()
    assert (lengths["paper", "train"] > 1).any()
    # The evaluation env of the individualistic policy: the shipped preset.
    assert armada.load_env_config("individualistic").observation_radius == 0.0


def test_no_expert_plans_no_demonstration(tmp_path):
    summary = train(TrainConfig.from_dict({**TINY, **CHANGES["paper-no-expert"]}), out=tmp_path / "run",
                    progress=False)
    assert summary["updates"] == 30 and summary["episodes"] > 0
    assert summary["expert_tasks"] == 0 and summary["expert_stored"] == 0
    # The paper preset's setting, the same run: its failed tasks are planned.
    paper = train(TrainConfig.from_dict(TINY), out=tmp_path / "paper", progress=False)
    assert paper["expert_tasks"] > 0 and paper["expert_stored"] > 0


def test_behaviour_cloning_clones_and_runs_no_sac_update(tmp_path):
    bc = {**CHANGES["paper-bc"], "demo_buffer": 5000, "prefill_demonstrations": 40, "bc_updates": 60}
    run = tmp_path / "run"
    summary = train(TrainConfig.from_dict({**TINY, **bc}), out=run, progress=False)
    assert summary["bc_steps"] == 60 and summary["updates"] == 0 and summary["env_steps"] == 0
    assert summary["expert_stored"] > 0  # the prefill's demonstrations
    assert (run / "bc.armadapl").exists() and (run / "policy.armadapl").exists()
    assert "eval_success" in summary


def test_base_presets_and_env_set_are_checked(tmp_path):
    child = tmp_path / "child.yaml"
    child.write_text("base: paper\nbatch: 512\n")
    c = TrainConfig.from_yaml(child)
    assert c.batch == 512 and c.replay == TrainConfig.from_yaml("paper").replay
    loop = tmp_path / "loop.yaml"
    loop.write_text("base: loop.yaml\n")
    with pytest.raises(ValueError, match="cycle"):
        TrainConfig.from_yaml(loop)
    missing = tmp_path / "orphan.yaml"
    missing.write_text("base: no-such-preset\n")
    with pytest.raises(FileNotFoundError, match="base"):
        TrainConfig.from_yaml(missing)
    with pytest.raises(ValueError, match="unknown env config fields"):
        TrainConfig.from_dict({"env_set": {"team_rewrd": 0.0}})
    with pytest.raises(ValueError, match="observation_radius"):
        TrainConfig.from_dict({"env_set": {"observation_radius": -1.0}})
    with pytest.raises(ValueError, match="total_env_steps"):
        TrainConfig.from_dict({"total_env_steps": -5})


def test_total_env_steps_ends_the_run(tmp_path):
    summary = train(TrainConfig.from_dict({**TINY, "total_updates": 10_000, "total_env_steps": 400}),
                    out=tmp_path / "run", progress=False)
    assert 400 <= summary["env_steps"] < 400 + 8 * 4 and summary["updates"] < 10_000


def test_table2_study_trains_evaluates_and_tabulates_rows(tmp_path):
    """research/table2.py in a tiny smoke mode: two rows trained at one budget, evaluated on the
    same tasks in their own envs, and tabulated beside the paper."""
    import importlib.util
    from pathlib import Path
    spec = importlib.util.spec_from_file_location("table2", Path(__file__).parents[2] / "research" / "table2.py")
    table2 = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(table2)
    runs, tasks = tmp_path / "runs", armada.generate_tasks(8, arms=(1, 2), seed=9, threads=1)
    tiny = {**TINY, "demo_buffer": 5000, "prefill_demonstrations": 20, "bc_updates": 20, "eval_tasks": 0, "total_updates": 0}
    for row in ("bc", "individualistic"):
        table2.train_row(row, runs, hours=0.05, env_steps=300, smoke=tiny if row == "bc" else
                         {**TINY, "eval_tasks": 0})
    results = tmp_path / "table2.jsonl"
    for row in ("bc", "individualistic"):
        r = table2.evaluate_row(row, runs, tasks, num_envs=4)
        assert r["tasks"] == 8 and set(r["success_by_arms"]) == {1, 2} and r["budget"]["total_env_steps"] == 300
        results.open("a").write(json.dumps(r) + "\n")
    bc = json.loads(results.read_text().splitlines()[0])
    assert bc["updates"] == 0 and bc["bc_steps"] == 20 and bc["env_steps"] == 0
    solo = json.loads(results.read_text().splitlines()[1])
    assert 300 <= solo["env_steps"] < 300 + 8 * 4 and solo["updates"] > 0
    text = table2.table(results)
    assert "No RL (BC)" in text and "Individualistic" in text and "0.403 / 0.685 / 0.645 / 0.852" in text
