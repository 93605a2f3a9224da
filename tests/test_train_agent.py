"""The agent's training loop end to end on a trivial toy task: learning, kill/resume, NaN guard, bad checkpoints."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from tensordict import TensorDict
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase, InitTracker, TransformedEnv

from lecrop_torchrl.planning import BatchedTdMpc2Planner
from lecrop_torchrl.training import AgentTraining, TrainingDiverged, episode_returns, train_agent
from lecrop_torchrl.training.envs import env_factory, eval_env_factory
from lecrop_torchrl.training.seed_actions import BiasedRandomActionEnv
from lecrop_torchrl.world_model import AgentConfig, CheckpointError, TdMpc2Agent, load_checkpoint

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[1]


class Toy1D(EnvBase):
    """Drive x to 0: x' = clip(x + 0.3a), reward 1 - |x'|, 40 steps, x0 ~ U(-1, 1).

    ``nan_after``: emit NaN observations from that many total steps on (NaN-guard test).
    """

    def __init__(self, seed: int = 0, length: int = 40, nan_after: int | None = None):
        super().__init__(batch_size=torch.Size([]))
        self.length, self.nan_after, self.total = length, nan_after, 0
        self.observation_spec = Composite(observation=Unbounded(shape=(2,)))
        self.action_spec = Bounded(-1.0, 1.0, shape=(1,))
        self.reward_spec = Unbounded(shape=(1,))
        self._set_seed(seed)

    def _set_seed(self, seed):
        self.rng = torch.Generator().manual_seed(int(seed or 0))

    def _obs(self):
        o = torch.stack([self.x, torch.tensor(self.t / self.length)])
        if self.nan_after is not None and self.total >= self.nan_after:
            o = o * float("nan")
        return o

    def _reset(self, td):
        self.x = torch.rand((), generator=self.rng) * 2 - 1
        self.t = 0
        return TensorDict({"observation": self._obs(), "done": torch.zeros(1, dtype=torch.bool),
                           "terminated": torch.zeros(1, dtype=torch.bool), "truncated": torch.zeros(1, dtype=torch.bool)}, [])

    def _step(self, td):
        self.x = (self.x + 0.3 * td["action"].reshape(())).clamp(-2, 2)
        self.t += 1
        self.total += 1
        done = torch.tensor([self.t >= self.length])
        return TensorDict({"observation": self._obs(), "reward": (1 - self.x.abs()).reshape(1),
                           "done": done, "terminated": torch.zeros(1, dtype=torch.bool), "truncated": done}, [])


def toy_factory(nan_after=None):
    return lambda seed: TransformedEnv(Toy1D(seed, nan_after=nan_after), InitTracker())


def config(tmp_path, **kw):
    cfg = yaml.safe_load((ROOT / "recipes/config/train_agent.yaml").read_text())
    cfg.pop("defaults"), cfg.pop("hydra")
    cfg["agent"] = yaml.safe_load((ROOT / "recipes/config/agent/tiny.yaml").read_text())
    cfg["env"] = {"name": "toy", "action_repeat": 1}
    cfg.update(task="toy", steps=200, eval_every=10_000, eval_episodes=4, eval_max_steps=40,
               checkpoint_every=10_000, progress=False, out=str(tmp_path / "run"))
    cfg.update(kw)
    return cfg


def random_return(n=8):
    from torchrl.envs import SerialEnv

    env = SerialEnv(n, [lambda i=i: toy_factory()(100 + i) for i in range(n)])
    policy = lambda td: td.set("action", env.action_spec.rand())  # noqa: E731
    return sum(episode_returns(env, policy, max_steps=40)) / n


@pytest.mark.slow
def test_a_few_hundred_steps_beat_random_on_a_trivial_task(tmp_path):
    torch.manual_seed(0)
    summary = train_agent(config(tmp_path, steps=400, eval_every=400, eval_episodes=8), make_env=toy_factory())
    learned = summary["evals"][-1]["return_mean"]
    rand = random_return()
    assert learned > rand + 5.0, (learned, rand)
    assert (Path(summary["out"]) / "eval.csv").read_text().count("\n") == 2
    assert json.loads((Path(summary["out"]) / "summary.json").read_text())["counters"]["agent_step"] == 400


def test_kill_and_resume_continues_and_repeats_the_next_update(tmp_path):
    k, extra = 130, 4
    full = train_agent(config(tmp_path / "a", steps=k + extra, checkpoint_every=k), make_env=toy_factory())
    first = train_agent(config(tmp_path / "b", steps=k, stop_before_update=True), make_env=toy_factory())
    assert first["counters"]["agent_step"] == k
    ck = first["checkpoint"]
    resumed = train_agent(config(tmp_path / "b", steps=k + extra, resume=ck), make_env=toy_factory())
    assert resumed["counters"]["agent_step"] == k + extra
    assert resumed["counters"]["updates"] == full["counters"]["updates"]
    ref = [h for h in full["history"] if h["agent_step"] == k]
    got = [h for h in resumed["history"] if h["agent_step"] == k]
    assert ref and got == ref  # the update after the checkpoint is exactly the uninterrupted one


class Killed(Exception):
    """Stands in for SIGKILL: the run stops in the middle of an iteration, writing nothing more."""


def _run_killed_at(monkeypatch, cfg, step):
    """Train ``cfg`` on the toy env and die at ``step``'s update, as a SIGKILL would."""
    from lecrop_torchrl.training import AgentTraining

    original = AgentTraining.update

    def update_then_die(self, s):
        if s == step:
            raise Killed
        original(self, s)

    monkeypatch.setattr(AgentTraining, "update", update_then_die)
    with pytest.raises(Killed):
        train_agent(cfg, make_env=toy_factory())
    monkeypatch.setattr(AgentTraining, "update", original)


def _state(path):
    """A checkpoint's weights, optimisers, counters, RNGs and buffer (the storage's written rows only: the
    rest of a lazily allocated storage is uninitialised memory)."""
    payload = torch.load(path, weights_only=False)
    buffer = payload["extra"]["buffer"]
    storage = buffer["_storage"]
    rows = lambda x: {k: rows(v) for k, v in x.items()} if isinstance(x, dict) else x[: storage["_len"]]  # noqa: E731
    rest = {k: v for k, v in buffer.items() if k != "_storage"}
    return (payload["agent"], payload["learner"], payload["counters"], payload["rng"]["torch"],
            payload["extra"]["env_rng"], rows(storage["_storage"]), rest)


def _assert_equal(a, b, where=""):
    if isinstance(a, torch.Tensor):
        assert torch.equal(a, b), where
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_equal(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_equal(x, y, f"{where}[{i}]")
    else:
        assert a == b, where


def test_a_run_killed_mid_episode_resumes_and_ends_bit_identical_to_an_uninterrupted_one(tmp_path, monkeypatch):
    """Kill at step 230 (inside an episode, after an evaluation and two checkpoints), resume from the
    checkpoint in a fresh AgentTraining, train on to 300: every update from the checkpoint on, the final
    weights, target nets, optimisers, value scale, counters and replay buffer equal the uninterrupted run's.

    Seed actions drift (seed_drift: the env wrapper's bias), the buffer stores float16 observations, and
    evaluations run between checkpoints: none of them may perturb the resumed stream."""
    from lecrop_torchrl.training import AgentTraining

    kw = dict(steps=300, checkpoint_every=100, eval_every=110, eval_episodes=2, seed_drift=0.5,
              buffer_dtype="float16")
    full = train_agent(config(tmp_path / "full", **kw), make_env=toy_factory())

    killed_cfg = config(tmp_path / "killed", **kw)
    _run_killed_at(monkeypatch, killed_cfg, 230)
    ckpt = Path(killed_cfg["out"]) / "checkpoint.pt"
    saved = torch.load(ckpt, weights_only=False)
    # due at 100 and 200, taken at the episode ends 120 and 200 (40-step episodes)
    assert saved["counters"]["agent_step"] == 200 and saved["extra"]["env_rng"] is not None
    stored = saved["extra"]["buffer"]["_storage"]
    assert stored["_storage"]["observation"].dtype == torch.float16
    assert stored["_storage"]["observation"].shape[0] == stored["_len"] == 200  # the written rows, not the capacity

    resumed = AgentTraining(config(tmp_path / "killed", **kw, resume=str(ckpt)), make_env=toy_factory()).run()
    assert resumed["counters"] == full["counters"]
    ref = [h for h in full["history"] if h["agent_step"] >= 200]
    assert len(ref) == 101 and resumed["history"] == ref  # step 200's update and every one after
    assert [e["return_mean"] for e in resumed["evals"]] == [e["return_mean"] for e in full["evals"]]
    _assert_equal(_state(Path(full["checkpoint"])), _state(ckpt))


def test_a_checkpoint_inside_an_episode_does_not_resume_identically_so_it_is_only_the_last(tmp_path):
    """The control for the test above: without the env's generators (a checkpoint inside an episode) the
    resumed run draws other episodes, and its updates part from the uninterrupted run's."""
    kw = dict(steps=190, checkpoint_every=10_000, seed_drift=0.5)
    full = train_agent(config(tmp_path / "full", **kw), make_env=toy_factory())
    first = train_agent(config(tmp_path / "b", **{**kw, "steps": 150}), make_env=toy_factory())
    assert torch.load(first["checkpoint"], weights_only=False)["extra"]["env_rng"] is None  # step 150: mid-episode
    resumed = train_agent(config(tmp_path / "b", **kw, resume=first["checkpoint"]), make_env=toy_factory())
    ref = [h for h in full["history"] if h["agent_step"] == 189]
    got = [h for h in resumed["history"] if h["agent_step"] == 189]
    assert ref and got and got != ref


def test_a_buffer_handed_to_a_resumed_run_keeps_its_transitions_and_updates_at_once(tmp_path):
    """train_lecropfollow's carry_buffer: phase 2 resumes without a saved buffer but goes on filling phase 1's."""
    first = train_agent(config(tmp_path / "first", steps=130, save_buffer=False), make_env=toy_factory())
    stored = len(first["buffer"])
    assert stored >= 120  # three whole 40-step episodes (the fourth is still in the episode writer)
    cfg = lambda name: config(tmp_path / name, steps=140, save_buffer=False, resume=first["checkpoint"])  # noqa: E731
    empty = train_agent(cfg("empty"), make_env=toy_factory())
    carried = train_agent(cfg("carried"), make_env=toy_factory(), buffer=first["buffer"])
    assert carried["buffer"] is first["buffer"] and len(carried["buffer"]) >= stored
    # the checkpoint (taken before step 130's update) holds one update fewer than the first run made; the
    # empty buffer then waits for a finished episode (none in 10 steps), the carried one redoes step 130's
    # update and updates at every step after
    at_checkpoint = first["counters"]["updates"] - 1
    assert empty["counters"]["updates"] == at_checkpoint
    assert carried["counters"]["updates"] == at_checkpoint + 1 + 10


def test_nan_loss_stops_with_a_clear_message_and_keeps_the_last_good_checkpoint(tmp_path):
    cfg = config(tmp_path, steps=400, checkpoint_every=120)
    with pytest.raises(TrainingDiverged, match="non-finite .*Last good checkpoint: .*checkpoint.pt"):
        train_agent(cfg, make_env=toy_factory(nan_after=150))
    agent = TdMpc2Agent(AgentConfig.from_dict(cfg["agent"]), 2, 1)
    payload = load_checkpoint(Path(cfg["out"]) / "checkpoint.pt", agent)
    assert payload["counters"]["agent_step"] == 120
    assert all(torch.isfinite(p).all() for p in agent.parameters())


def test_resume_from_corrupt_or_mismatched_checkpoint_fails_clearly(tmp_path):
    run = train_agent(config(tmp_path / "a", steps=110, stop_before_update=True), make_env=toy_factory())
    bad = tmp_path / "bad.pt"
    bad.write_bytes(Path(run["checkpoint"]).read_bytes()[:1000])
    with pytest.raises(CheckpointError, match="corrupt"):
        train_agent(config(tmp_path / "b", resume=str(bad)), make_env=toy_factory())
    cfg = config(tmp_path / "c", resume=run["checkpoint"])
    cfg["agent"]["latent_dim"] = 16
    with pytest.raises(CheckpointError, match="latent_dim"):
        train_agent(cfg, make_env=toy_factory())


def test_planner_primer_and_collector_carry_warm_start(tmp_path):
    """The env primer + collector hand the fitted mean back to the planner at the next step."""
    from torchrl.collectors import Collector

    seen = []

    class Recording(BatchedTdMpc2Planner):
        def forward(self, td):
            prev, init = td.get(self.prev_mean_key).clone(), td.get("is_init").clone()
            out = super().forward(td)
            seen.append((prev, init, out.get(self.next_prev_mean_key).clone()))
            return out

    agent = TdMpc2Agent(AgentConfig.from_dict(config(tmp_path)["agent"]), 2, 1)
    planner = Recording(agent, expose_plan=False)
    env = toy_factory()(0).append_transform(planner.make_tensordict_primer())
    col = Collector(env, planner, frames_per_batch=45, total_frames=45)
    next(iter(col))
    col.shutdown()
    seen = seen[-45:]  # the collector calls the policy once more at construction (spec probing)
    assert len(seen) == 45
    for t in range(1, 45):
        prev, init, _ = seen[t]
        if t == 40:  # first step of the second episode
            assert bool(init)
        else:
            assert not bool(init)
            assert torch.allclose(prev, seen[t - 1][2])  # the previous fitted mean came back


def test_drifting_seed_actions_hold_a_bias_per_episode_and_reach_the_collector():
    """Collector seed frames come from the env's ``rand_action``: one bias per episode, redrawn at reset."""
    from torchrl.collectors import Collector

    torch.manual_seed(0)
    env = BiasedRandomActionEnv(Toy1D(0), InitTracker(), drift=1.0, noise=0.05)
    col = Collector(env, None, frames_per_batch=120, total_frames=120, init_random_frames=120)
    data = next(iter(col))
    col.shutdown()
    a = data["action"].reshape(3, 40)  # three 40-step episodes
    assert a.abs().max() <= 1.0
    assert (a.std(1) < 0.1).all()  # steady within an episode (noise 0.05 of the half range)
    assert (a.mean(1)[1:] - a.mean(1)[:-1]).abs().min() > 0.1  # a fresh bias per episode (this seed)
    with pytest.raises(ValueError, match="seed_drift"):
        BiasedRandomActionEnv(Toy1D(0), drift=0.0)


def test_hydra_config_composes_for_both_envs():
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(str(ROOT / "recipes/config"), version_base="1.3"):
        dmc = compose("train_agent", overrides=["env=dmc", "task=cartpole-balance", "agent=cpu"])
        crop = compose("train_agent", overrides=["env=crop_row", "agent=paper", "env.perception=backbone"])
    assert dmc.env.name == "dmc" and dmc.agent.name == "cpu" and dmc.task == "cartpole-balance"
    assert crop.env.perception == "backbone" and crop.agent.latent_dim == 512
    AgentConfig.from_dict(dict(crop.agent))


def test_eval_overrides_change_only_the_evaluation_world():
    """``eval_overrides`` builds the evaluation env from the training scenario with those fields replaced."""

    train = lambda seed: None  # noqa: E731 - the training factory is returned as it is without overrides
    cfg = {"env": {"name": "crop_row", "scenario": "tasks/train_cylinders.yaml", "perception": "analytic",
                   "overrides": {"row_length": 10.0}}, "eval_overrides": {}}
    assert eval_env_factory(cfg, train) is train
    cfg["eval_overrides"] = {"terrain": {"roughness": 0.01, "bump_height": 0.03}}
    env = eval_env_factory(cfg, train)(0)
    scenario = env.base_env.scenario
    assert scenario.terrain["bump_height"] == 0.03 and scenario.row_length == 10.0 and scenario.stage == "cylinders"
    env.close()
    with pytest.raises(ValueError, match="eval_overrides"):
        eval_env_factory({"env": {"name": "dmc"}, "eval_overrides": {"terrain": {}}}, train)


def test_steps_count_env_step_calls_whatever_the_action_repeat(tmp_path):
    """TD-MPC2 and TorchRL count env.step calls; the action repeat only scales the simulator steps."""
    cfg = config(tmp_path, steps=120, eval_every=60, stop_before_update=True)
    cfg["env"]["action_repeat"] = 2
    summary = train_agent(cfg, make_env=toy_factory())
    assert summary["counters"]["agent_step"] == 120 and summary["counters"]["sim_step"] == 240
    assert [(e["step"], e["sim_step"]) for e in summary["evals"]] == [(60, 120)]


class Cliff(Toy1D):
    """A cart on a ledge: v' = clip(v + 0.2a, ±1), x' = x + 0.2v'; falling off (|x'| > 1) terminates; reward 1
    a step alive; 100 steps. Starts x0 ~ U(-0.9, 0.9), v0 ~ U(-1, 1). Observation (x, v); Toy1D's specs and
    seeding."""

    def _flags(self, done, terminated):
        return {"done": torch.tensor([done]), "terminated": torch.tensor([terminated]),
                "truncated": torch.tensor([done and not terminated])}

    def _reset(self, td):
        self.x = torch.rand((), generator=self.rng) * 1.8 - 0.9
        self.v = torch.rand((), generator=self.rng) * 2 - 1
        self.t = 0
        return TensorDict({"observation": torch.stack([self.x, self.v]), **self._flags(False, False)}, [])

    def _step(self, td):
        self.v = (self.v + 0.2 * td["action"].reshape(())).clamp(-1, 1)
        self.x = self.x + 0.2 * self.v
        self.t += 1
        fell = bool(self.x.abs() > 1)
        return TensorDict({"observation": torch.stack([self.x, self.v]), "reward": torch.ones(1),
                           **self._flags(fell or self.t >= 100, fell)}, [])


@pytest.mark.slow
def test_the_value_learns_which_states_are_lost_corr_q_return_rises(tmp_path):
    """A learning signal, not a constant: on held-out episodes of random actions (which fall off the ledge
    at all kinds of times), corr(Q(h(o), a), discounted return that followed) of the agent after 300 steps is
    high, where the untrained agent's is undefined (a constant Q) or low. Discount 0.8: the return is
    mostly whether the cart falls within a few steps, not how many steps the episode had left."""
    from torchrl.envs import SerialEnv

    from lecrop_torchrl.training import episode_stats
    from lecrop_torchrl.world_model import agent_from_checkpoint

    torch.manual_seed(0)
    cfg = config(tmp_path, steps=300)
    cfg["agent"].update(episodic=True, discount=0.8)
    make = lambda seed: TransformedEnv(Cliff(seed), InitTracker())  # noqa: E731
    summary = train_agent(cfg, make_env=make)
    held_out = SerialEnv(16, [lambda i=i: make(500 + i) for i in range(16)])
    random_actions = lambda td: td.set("action", held_out.action_spec.rand())  # noqa: E731

    def corr(agent):
        held_out.set_seed(500)
        torch.manual_seed(1)
        stats = episode_stats(held_out, random_actions, max_steps=100, agent=agent, discount=0.8)
        assert sum(stats["terminated"]) >= 8  # episodes that include failures
        return stats["q_return_corr"]

    untrained = corr(TdMpc2Agent(AgentConfig.from_dict(cfg["agent"]), 2, 1))
    trained = corr(agent_from_checkpoint(summary["checkpoint"]))
    before = 0.0 if untrained != untrained else untrained  # NaN: Q constant (the zero-initialised head)
    print(f"corr(Q, return): untrained {untrained}, trained {trained}")
    # measured after 300 steps: 0.57 (EPYC Zen 3, AVX2), 0.40-0.41 (EPYC Zen 4, AVX-512: other kernels, another
    # trajectory; 0.41-0.51 after 600 steps over three seeds); a constant or untrained Q gives NaN or about 0
    assert trained > 0.3 and trained > before + 0.3, (untrained, trained)


class Countdown(Toy1D):
    """Reward 1 a step; half the episodes crash (terminate) after U{20..80} steps, the others never end. The
    observation is the number of steps left to the crash (-1: none), so a perfect Q can be written down."""

    def _reset(self, td):
        crash = bool(torch.rand((), generator=self.rng) < 0.5)
        self.left = int(torch.randint(20, 81, (), generator=self.rng)) if crash else -1
        return TensorDict({"observation": self._count(), **Cliff._flags(self, False, False)}, [])

    def _count(self):
        return torch.tensor([float(self.left), 0.0])

    def _step(self, td):
        self.left = self.left - 1 if self.left > 0 else self.left
        crashed = self.left == 0
        return TensorDict({"observation": self._count(), "reward": torch.ones(1),
                           **Cliff._flags(self, crashed, crashed)}, [])


def test_corr_q_return_counts_only_the_steps_whose_return_is_known():
    """Known answer: with the true value as Q, the correlation over the steps whose return is known (the crashed
    episodes' here, where the discount to the cut never falls below 5 %) is 1; counting the steps of the episodes
    cut at ``max_steps`` too (``return_tolerance=1``, the sum of the rewards left before the cut) drags a perfect
    Q's correlation far below it."""
    from types import SimpleNamespace

    from torchrl.envs import SerialEnv

    from lecrop_torchrl.training import episode_stats

    gamma = 0.99

    def true_q(z, a, reduction):  # steps left k (the current one included) -> sum of gamma^i, i < k; -1: no end
        k = z[..., 0]
        return torch.where(k < 0, torch.full_like(k, 1 / (1 - gamma)), (1 - gamma ** k) / (1 - gamma))

    agent = SimpleNamespace(encoder=lambda o: o, q_ensemble=SimpleNamespace(reduce_values=true_q), termination=None)
    env = SerialEnv(8, [lambda i=i: Countdown(seed=i) for i in range(8)])
    zero = lambda td: td.set("action", torch.zeros(8, 1))  # noqa: E731

    def stats(**kw):
        env.set_seed(0)
        return episode_stats(env, zero, max_steps=150, agent=agent, discount=gamma, **kw)

    known, every = stats(), stats(return_tolerance=1.0)
    print(f"corr(Q, return): known steps {known['q_return_corr']:.4f}, every step {every['q_return_corr']:.4f}")
    crashed = [length for length, t in zip(known["lengths"], known["terminated"], strict=True) if t]
    assert 0 < len(crashed) < 8  # both kinds of episode
    assert known["q_return_steps"] == sum(crashed)
    assert known["q_return_corr"] > 0.999
    assert every["q_return_steps"] == sum(known["lengths"]) and every["q_return_corr"] < 0.8, every["q_return_corr"]


def test_the_value_probe_scores_a_true_q_and_a_readout_of_what_the_observation_holds():
    """Known answer on the countdown: the kept rows line up with their returns (a true Q equals the return on
    every known step, so its held-out correlation is 1), a ridge readout of the observation recovers the return
    (above 0.9), and once the returns are shuffled across steps neither Q nor the readout finds anything."""
    from types import SimpleNamespace

    from torchrl.envs import SerialEnv

    from lecrop_torchrl.training import episode_stats
    from lecrop_torchrl.training.value_probe import features, probe_value

    gamma = 0.99

    def true_q(z, a, reduction):
        k = z[..., 0]
        return torch.where(k < 0, torch.full_like(k, 1 / (1 - gamma)), (1 - gamma ** k) / (1 - gamma))

    agent = SimpleNamespace(encoder=lambda o: o, q_ensemble=SimpleNamespace(reduce_values=true_q), termination=None)
    env = SerialEnv(18, [lambda i=i: Countdown(seed=i) for i in range(18)])
    env.set_seed(0)
    zero = lambda td: td.set("action", torch.zeros(18, 1))  # noqa: E731
    steps = episode_stats(env, zero, max_steps=150, agent=agent, discount=gamma, keep_steps=True)["steps"]
    known = steps["known"]
    assert known.any() and (~known).any()
    assert torch.allclose(steps["q"][known], steps["ret"][known], rtol=1e-5)
    assert torch.allclose(true_q(steps["latent"], None, "avg"), steps["q"])  # each row's latent is its own step's
    scores = probe_value(steps, ["latent_action"])
    assert scores["q"]["corr"] > 0.999 and scores["latent_action"]["corr"] > 0.9, scores
    shuffled = dict(steps, ret=steps["ret"][torch.randperm(len(known), generator=torch.Generator().manual_seed(0))])
    noise = probe_value(shuffled, ["latent_action"])
    assert abs(noise["q"]["corr"]) < 0.3 and abs(noise["latent_action"]["corr"]) < 0.3, noise
    with pytest.raises(ValueError, match="offset"):
        features(steps, "pose")  # the countdown has no ground-truth pose


def test_the_value_probe_world_takes_perturbed_starts_and_names_bad_overrides():
    """``probe_world`` puts scenario fields on the checkpoint's evaluation world: starts drawn within ±25° reach
    headings the training world's ±10° never gives; a non-mapping or a non-crop_row config is refused by name."""
    from lecrop_torchrl.training.value_probe import probe_world

    train = {"env": {"name": "crop_row", "scenario": "tasks/train_cylinders.yaml", "perception": "backbone",
                     "overrides": {"row_length": 10.0}}, "eval_overrides": {}}
    wide = {"start": {"lane": "center", "offset": [-0.2, 0.2], "heading": [-25.0, 25.0]}}

    def start_headings(cfg):
        env, out = eval_env_factory(cfg, env_factory(cfg))(0), []
        for seed in range(12):
            env.set_seed(seed)
            out.append(abs(float(env.reset()["info", "heading_error"])))
        env.close()
        return np.degrees(out)

    plain = probe_world(train, perception="analytic")
    assert plain["env"]["perception"] == "analytic" and train["env"]["perception"] == "backbone"
    assert start_headings(plain).max() <= 10.5
    perturbed = start_headings(probe_world(train, perception="analytic", overrides=wide))
    assert perturbed.max() > 12.0 and perturbed.max() <= 25.5
    with pytest.raises(ValueError, match="overrides='bad'"):
        probe_world(train, overrides="bad")
    with pytest.raises(ValueError, match="crop_row"):
        probe_world({"env": {"name": "dmc"}})


def test_a_compact_buffer_state_loads_back_to_the_same_samples_and_writes():
    """The checkpoint keeps a buffer's written rows only; loaded back (padded to its capacity) it samples what
    the original samples and the next episode lands where the original's does."""
    from tensordict import TensorDict

    from lecrop_torchrl.training.replay import buffer_state, load_buffer_state, make_buffer

    def episode(seed, n=12):
        g = torch.Generator().manual_seed(seed)
        done = torch.zeros(n, 1, dtype=torch.bool)
        done[-1] = True
        return TensorDict({"observation": torch.randn(n, 5, generator=g), "action": torch.randn(n, 2, generator=g),
                           ("next", "observation"): torch.randn(n, 5, generator=g),
                           ("next", "reward"): torch.randn(n, 1, generator=g),
                           ("next", "terminated"): torch.zeros(n, 1, dtype=torch.bool), ("next", "done"): done}, [n])

    a = make_buffer(100, 3, 4, dtype="float16", seed=3)
    for s in range(3):
        a.extend(episode(s))
    state = buffer_state(a)
    assert state["_storage"]["_storage"]["observation"].shape[0] == 36 and state["_storage"]["compact_capacity"] == 100
    b = make_buffer(100, 3, 4, dtype="float16", seed=99)
    load_buffer_state(b, torch.load(_roundtrip(state), weights_only=False))
    assert len(b) == 36
    for _ in range(3):
        _assert_equal(a.sample().to_dict(), b.sample().to_dict())
    a.extend(episode(7))
    b.extend(episode(7))
    assert len(a) == len(b) == 48
    rows = lambda sd: {k: v[:48] for k, v in sd["_storage"]["_storage"].items()}  # noqa: E731 (the rest is unwritten)
    _assert_equal(rows(a.state_dict()), rows(b.state_dict()))


def _roundtrip(obj):
    import io

    f = io.BytesIO()
    torch.save(obj, f)
    f.seek(0)
    return f


def test_a_new_phase_resumes_the_weights_without_the_checkpoints_buffer(tmp_path, capsys):
    """resume_buffer=false (phase 2 of train_lecropfollow): counters and weights come back, the buffer starts
    empty even though the checkpoint holds one; resume_buffer=true (a killed phase) gets it back whole."""
    from lecrop_torchrl.training import AgentTraining

    first = train_agent(config(tmp_path / "p1", steps=120), make_env=toy_factory())
    ck = first["checkpoint"]
    assert len(first["buffer"]) > 0 and "buffer" in torch.load(ck, weights_only=False)["extra"]
    fresh = AgentTraining(config(tmp_path / "p1", steps=160, resume=ck, resume_buffer=False), make_env=toy_factory())
    assert fresh.counters["agent_step"] == 120 and len(fresh.buffer) == 0
    assert "resume_buffer=false" in capsys.readouterr().err
    again = AgentTraining(config(tmp_path / "p1", steps=160, resume=ck), make_env=toy_factory())
    assert len(again.buffer) == len(first["buffer"])


def test_the_resume_plan_of_a_two_phase_run(tmp_path):
    """From nothing, inside phase 1, at its end, inside phase 2, finished, finished and given more steps; a checkpoint
    of another run is refused."""
    from lecrop_torchrl.training.phases import resume_plan

    ck = tmp_path / "checkpoint.pt"

    def write(done, target):
        torch.save({"counters": {"agent_step": done}, "extra": {"config": {"steps": target}}}, ck)

    assert resume_plan(ck, 100, 300) == {"phase1": {"resume": None},
                                         "phase2": {"resume": str(ck), "resume_buffer": False}, "at": 0}
    write(40, 100)
    assert resume_plan(ck, 100, 300)["phase1"] == {"resume": str(ck)}
    write(100, 100)
    plan = resume_plan(ck, 100, 300)
    assert plan["phase1"] is None and plan["phase2"] == {"resume": str(ck), "resume_buffer": False}
    write(180, 300)
    plan = resume_plan(ck, 100, 300)
    assert plan["phase1"] is None and plan["phase2"] == {"resume": str(ck), "resume_buffer": True} and plan["at"] == 180
    write(300, 300)
    assert resume_plan(ck, 100, 300)["phase2"] is None
    write(50, 200)
    with pytest.raises(ValueError, match="checkpoint.pt: its phase runs to 200"):
        resume_plan(ck, 100, 300)
    write(150, 200)  # an unfinished phase 2 of another budget is not this run's
    with pytest.raises(ValueError, match="checkpoint.pt: its phase runs to 200"):
        resume_plan(ck, 100, 300)
    write(200, 200)  # a finished phase 2 given a longer budget goes on, with its buffer
    plan = resume_plan(ck, 100, 300)
    assert plan["phase1"] is None and plan["phase2"] == {"resume": str(ck), "resume_buffer": True} and plan["at"] == 200
    with pytest.raises(ValueError, match="checkpoint.pt: its phase runs to 200"):
        resume_plan(ck, 100, 150)  # ... never a shorter one


def _scripted_evaluations(monkeypatch, returns):
    """Evaluations that return the next of ``returns`` (one episode each), in order."""
    left = list(returns)
    monkeypatch.setattr(AgentTraining, "_evaluate", lambda self: {
        "returns": [left.pop(0)], "lengths": [1.0], "terminated": [0.0],
        "q_return_corr": 0.0, "term_recall": float("nan"), "term_false_pos": 0.0})


def test_a_resumed_phase_keeps_the_best_evaluation_from_before_the_interruption(tmp_path, monkeypatch):
    # evaluations at 40, 80 (the best, 9.0), 120; the checkpoint at 120 precedes its evaluation, which the resumed
    # run re-does (3.0) before 160 scores 4.0
    _scripted_evaluations(monkeypatch, [5.0, 9.0, 3.0, 3.0, 4.0])
    kw = dict(steps=160, eval_every=40, checkpoint_every=40, keep_best=True)
    first = train_agent(config(tmp_path, **{**kw, "steps": 120}), make_env=toy_factory())
    ck = Path(first["checkpoint"])
    ckpt = torch.load(ck, weights_only=False)
    assert ckpt["extra"]["keep_best_since"] == 0
    ckpt["extra"]["config"]["steps"] = 160  # as if the run had been killed at 120 on its way to 160
    torch.save(ckpt, ck)
    best = Path(first["out"]) / "best.pt"
    assert torch.load(best, weights_only=False)["counters"]["agent_step"] == 80
    train_agent(config(tmp_path, **kw, resume=str(ck)), make_env=toy_factory())
    assert torch.load(best, weights_only=False)["counters"]["agent_step"] == 80  # 4.0 at 160 does not beat 9.0


def test_a_new_phase_or_an_explicit_window_selects_only_its_own_evaluations(tmp_path, monkeypatch):
    # phase 1 to 80 (evaluations 9.0, 8.0), then a new phase to 160 from its checkpoint (taken before the 80
    # evaluation, which the new phase re-does outside its window): its 2.0 at 120 is its best
    _scripted_evaluations(monkeypatch, [9.0, 8.0, 8.0, 2.0, 1.0, 7.0, 6.9, 6.5, 6.0, 5.0])
    first = train_agent(config(tmp_path / "a", steps=80, eval_every=40, checkpoint_every=40, keep_best=True),
                        make_env=toy_factory())
    kw = dict(steps=160, eval_every=40, checkpoint_every=40, keep_best=True)
    train_agent(config(tmp_path / "a", **kw, resume=first["checkpoint"]), make_env=toy_factory())
    assert torch.load(Path(first["out"]) / "best.pt", weights_only=False)["counters"]["agent_step"] == 120
    # keep_best_since=0: phase 1's 7.0 at 40 (no best.pt of its own) stands against the new phase's 6.5, 6.0, 5.0
    run = train_agent(config(tmp_path / "b", steps=80, eval_every=40, checkpoint_every=40), make_env=toy_factory())
    train_agent(config(tmp_path / "b", **kw, resume=run["checkpoint"], keep_best_since=0), make_env=toy_factory())
    assert not (Path(run["out"]) / "best.pt").exists()


def test_a_checkpoint_without_its_buffer_remakes_it_from_the_episode_log_and_resumes_identically(tmp_path,
                                                                                                  monkeypatch):
    """save_buffer=replay: the checkpoint keeps each episode's env generator states and actions instead of the
    transitions; a resume re-drives them into the buffer. Killed at step 230 and resumed, the run's updates,
    evaluations, counters and final buffer equal the uninterrupted run's, bit for bit."""
    from lecrop_torchrl.training import AgentTraining

    kw = dict(steps=300, checkpoint_every=100, eval_every=110, eval_episodes=2, seed_drift=0.5,
              buffer_dtype="float16")
    full = train_agent(config(tmp_path / "full", **kw), make_env=toy_factory())
    killed_cfg = config(tmp_path / "killed", **kw, save_buffer="replay")
    _run_killed_at(monkeypatch, killed_cfg, 230)
    ckpt = Path(killed_cfg["out"]) / "checkpoint.pt"
    saved = torch.load(ckpt, weights_only=False)["extra"]
    assert "buffer" not in saved and saved["buffer_meta"]["_storage"]["_len"] == 200
    assert [len(e["actions"]) for e in saved["episode_log"]["episodes"]] == [40] * 5

    resumed = AgentTraining(config(tmp_path / "killed", **kw, save_buffer="replay", resume=str(ckpt)),
                            make_env=toy_factory()).run()
    assert resumed["counters"] == full["counters"]
    ref = [h for h in full["history"] if h["agent_step"] >= 200]
    assert len(ref) == 101 and resumed["history"] == ref
    assert [e["return_mean"] for e in resumed["evals"]] == [e["return_mean"] for e in full["evals"]]
    a, b = full["buffer"], resumed["buffer"]
    assert len(a) == len(b) == 280
    _assert_equal(a.storage._storage[:280].to_dict(), b.storage._storage[:280].to_dict())


def test_an_episode_log_replayed_in_another_env_is_refused_with_the_episode_named(tmp_path):
    from lecrop_torchrl.training.episode_log import EpisodeLog, regenerate
    from lecrop_torchrl.training.replay import EpisodeWriter, make_buffer

    run = train_agent(config(tmp_path / "a", steps=90, save_buffer="replay"), make_env=toy_factory())
    log = EpisodeLog()
    log.load_state_dict(torch.load(run["checkpoint"], weights_only=False)["extra"]["episode_log"])
    assert len(log.episodes) == 2
    shorter = TransformedEnv(Toy1D(0, length=30), InitTracker())  # another world: episodes end sooner
    with pytest.raises(ValueError, match="episode 0 re-driven ended at step 30 of the 40"):
        regenerate(log, shorter, EpisodeWriter(make_buffer(1000, 3, 8)), where="ck.pt")
    log.complete = False
    with pytest.raises(ValueError, match="ck.pt: its episode log does not cover"):
        regenerate(log, toy_factory()(0), EpisodeWriter(make_buffer(1000, 3, 8)), where="ck.pt")


@pytest.mark.parametrize("perception", ["analytic", "backbone"])
def test_the_crop_row_buffer_remade_from_its_episode_log_is_the_collected_one(tmp_path, perception):
    """On the crop-row env (randomised cylinder worlds, rendered and read by the backbone where asked), the
    episodes re-driven from the log give the transitions the collector wrote, bit for bit, in the same order:
    the env's generators and the logged actions fix everything the buffer holds."""
    from lecrop_torchrl.training import AgentTraining
    from lecrop_torchrl.training.episode_log import regenerate
    from lecrop_torchrl.training.replay import EpisodeWriter, make_buffer

    steps = 200 if perception == "analytic" else 150
    cfg = config(tmp_path / perception, steps=steps, save_buffer="replay",
                 env={"name": "crop_row", "scenario": "tasks/train_cylinders.yaml", "perception": perception,
                      "action_repeat": 1, "overrides": {"row_length": 3.0}})
    cfg["agent"].update(seed_steps=steps)  # random (drifting) actions only: no update, the env is what is tested
    run = AgentTraining(cfg)
    summary = run.run()
    log = run.episode_log
    assert log.complete and len(log.episodes) >= 2 and log.steps == len(summary["buffer"])
    again = make_buffer(1000, 3, 8)
    regenerate(log, run.factory(run.seed), EpisodeWriter(again))
    n = len(summary["buffer"])
    _assert_equal(summary["buffer"].storage._storage[:n].to_dict(), again.storage._storage[:n].to_dict())


def test_the_level_of_a_state_blind_q_under_slices_and_under_uniform_weighting():
    """Known answers: an episode of 5 transitions in slices of 3 with rho 0.5 weighs [1, 1.5, 1.75, 0.75, 0.25]
    over its 3 slices (its last transition only ever a slice's last); without terminations every weighting gives
    r / (1 - gamma); a short terminated episode counts as much as a long one under slices (episodes are drawn
    uniformly), a long one less than under uniform weighting."""
    import numpy as np

    from lecrop_torchrl.training.value_probe import slice_weights, state_blind_q

    assert np.allclose(slice_weights(5, 3, 0.5) * 3, [1, 1.5, 1.75, 0.75, 0.25])
    assert not slice_weights(2, 3, 0.5).any()
    kw = dict(horizon=3, rho=0.5, discount=0.99)
    none = state_blind_q([100, 50], [False, False], 0.5, **kw)
    assert none["uniform"] == pytest.approx(50.0) and none["slices"] == pytest.approx(50.0)
    long_end = state_blind_q([100, 50], [True, False], 0.5, **kw)
    assert long_end["terminal_share_uniform"] == pytest.approx(1 / 150)
    assert long_end["terminal_share_slices"] == pytest.approx(0.25 / 98 / (2 * 1.75))
    assert long_end["uniform"] < long_end["slices"] < long_end["no_termination"]
    short_end = state_blind_q([100, 5], [False, True], 0.5, **kw)
    assert short_end["terminal_share_slices"] == pytest.approx(0.25 / 3 / (2 * 1.75))
    with pytest.raises(ValueError, match="terminated flags"):
        state_blind_q([100, 50], [True], 0.5, **kw)
