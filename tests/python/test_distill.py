"""Distilling the shipped planner into its network: the warm-started cloner and the DAgger loop
that labels the states the student visits with the teacher's actions."""

import json

import numpy as np
import pytest

import armada
from armada import _core
from armada.batches import mixed_batch
from armada.distill import DistillOptions, distill, label_rollouts

_learn = pytest.importorskip("armada._learn")


def network():
    """The shipped network alone, deterministic."""
    policy = armada.pretrained_policy()
    policy.set_sampling(0.0)
    return policy


class Constant:
    """A teacher that always moves every joint by the same step."""

    def __init__(self, step=0.02):
        self.step = step

    def act(self, obs):
        return np.full(np.shape(obs["length"]) + (6,), self.step)


def test_a_warm_started_cloner_begins_at_the_policy_and_moves_from_it():
    policy = network()
    arrays = policy.arrays()
    bc = _learn.BehaviourCloning.from_arrays(arrays, lr=1e-3)
    start = bc.arrays()
    assert all(np.array_equal(np.asarray(arrays[k]), np.asarray(start[k])) for k in arrays)
    env = armada.VecEnv(num_envs=2, tasks=armada.generate_tasks(2, arms=(3, 3), seed=4))
    obs, _ = env.reset(seed=0)
    seq = obs["sequence"].reshape(-1, *obs["sequence"].shape[2:])
    length = obs["length"].reshape(-1)
    # The exported start acts as the policy does.
    np.testing.assert_allclose(_core.Policy.from_arrays(start).act(obs), policy.act(obs), atol=1e-6)
    first = bc.update(seq, length, np.full((len(length), 6), 0.03, np.float32))
    for _ in range(20):
        last = bc.update(seq, length, np.full((len(length), 6), 0.03, np.float32))
    assert last < first
    bad = dict(arrays)
    del bad["mlp.0.weight"]
    with pytest.raises(ValueError, match="mlp.0.weight"):
        _learn.BehaviourCloning.from_arrays(bad)
    bad = dict(arrays, components=np.array([3]))
    with pytest.raises(ValueError, match="components"):
        _learn.BehaviourCloning.from_arrays(bad)


def test_rollouts_store_the_teachers_action_for_every_running_arm():
    tasks = armada.generate_tasks(6, arms=(1, 3), seed=11)
    buf = _core.ReplayBuffer(100000, seed=0)
    teacher = Constant(0.02)
    info = label_rollouts(network(), teacher, tasks, buf, beta=0.0, num_envs=3, seed=1)
    assert info["episodes"] == 6 and info["student_episodes"] == 6 and info["labels"] == len(buf) > 0
    batch = buf.sample(256)
    np.testing.assert_allclose(batch["actions"], 0.02)  # the teacher's labels, not the student's actions
    # The student drove: its episodes are those run_episodes gives the student alone.
    alone = armada.run_episodes(network(), tasks, num_envs=3)
    assert info["student_success"] == pytest.approx(alone["success"].mean())
    # Every label is an arm-step of a running arm, counted as the episodes ran.
    assert info["labels"] == int((alone["steps"] * alone["num_arms"]).sum())
    # beta 1: the teacher drives every episode.
    all_taught = label_rollouts(network(), teacher, tasks, _core.ReplayBuffer(100000), beta=1.0,
                                num_envs=3)
    assert all_taught["student_episodes"] == 0 and np.isnan(all_taught["student_success"])


def test_labels_the_filter_changed_go_to_their_own_buffer_and_are_weighted_up():
    tasks = armada.generate_tasks(8, arms=(3, 4), seed=14)
    plain, kept, changed = (_core.ReplayBuffer(200000, seed=0) for _ in range(3))
    one = label_rollouts(network(), armada.pretrained_planner(seed=0), tasks, plain, num_envs=4, seed=2)
    teacher = armada.pretrained_planner(seed=0)
    split = label_rollouts(network(), teacher, tasks, kept, num_envs=4, seed=2, filtered=changed)
    # The same episodes: the labels are split between the buffers, the filter's changes in the second
    # (the teacher also counts its changes on the runs after each task's first, which are not labelled).
    assert split["labels"] == one["labels"] == len(kept) + len(changed)
    assert 0 < len(changed) <= teacher.changed
    batch = mixed_batch(kept, changed, 200, 0.5)
    assert batch["obs"].shape[0] == batch["length"].shape[0] == batch["actions"].shape[0] == 200
    assert batch["obs"].shape[1] >= int(batch["length"].max()) and batch["extra"].sum() == 100
    np.testing.assert_array_equal(batch["extra"][:100], 1.0)  # the filtered labels first
    # Without a filtered buffer, or with an empty one, the batch is the main buffer's alone.
    assert mixed_batch(kept, None, 50, 0.5)["obs"].shape[0] == 50
    assert mixed_batch(kept, _core.ReplayBuffer(10), 50, 0.5)["obs"].shape[0] == 50
    with pytest.raises(TypeError, match="Shielded"):
        label_rollouts(network(), Constant(0.0), tasks, kept, filtered=changed)
    with pytest.raises(ValueError, match="filtered_fraction"):
        DistillOptions(filtered_fraction=1.0)


def test_distill_fits_the_student_to_the_teacher_and_resumes(tmp_path):
    tasks = armada.generate_tasks(6, arms=(1, 2), seed=12)
    o = DistillOptions(rounds=2, tasks_per_round=3, updates_per_round=20, batch=64, lr=1e-3, num_envs=3,
                       buffer=20000)
    out = tmp_path / "run"
    teacher = armada.pretrained_planner(seed=0)  # the shipped planner, whose filter's share is counted
    student, report = distill(tasks, DistillOptions(**{**o.__dict__, "rounds": 1}), teacher=teacher, out=out,
                              progress=False)
    rounds = [json.loads(x) for x in (out / "rounds.jsonl").read_text().splitlines()]
    assert len(rounds) == 1 and rounds[0]["update"] == 20 and 0 < rounds[0]["filtered"] < 1
    assert (out / "student.armadapl").exists()
    # Resuming continues from the saved student and its rounds.
    student, report = distill(tasks, o, teacher=Constant(0.0), out=out, resume=True, progress=False)
    assert [r["round"] for r in report["rounds"]] == [1, 2] and report["rounds"][-1]["update"] == 40
    assert report["rounds"][-1]["beta"] == 0.0
    # The student learns the teacher's labels: a constant teacher pulls its actions toward the constant.
    one = armada.generate_tasks(4, arms=(1, 1), seed=13)
    env = armada.VecEnv(num_envs=2, tasks=one)
    obs, _ = env.reset(seed=0)
    before = np.abs(network().act(obs) - 0.05)[obs["length"] > 0].mean()
    learnt, _ = distill(one, DistillOptions(rounds=1, tasks_per_round=4, updates_per_round=150, batch=64, lr=1e-3,
                                            buffer=20000, num_envs=4), teacher=Constant(0.05), progress=False)
    after = np.abs(learnt.act(obs) - 0.05)[obs["length"] > 0].mean()
    assert after < 0.5 * before


def test_bad_distill_options_are_refused():
    with pytest.raises(ValueError, match="rounds"):
        DistillOptions(rounds=0)
    with pytest.raises(ValueError, match="beta"):
        DistillOptions(beta=1.5)
    with pytest.raises(ValueError, match="unknown distill options"):
        DistillOptions.from_dict({"roundz": 3})
    with pytest.raises(TypeError, match="act"):
        distill(armada.generate_tasks(2, arms=(1, 1), seed=1), DistillOptions(rounds=1), teacher=object(),
                progress=False)
