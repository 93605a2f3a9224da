"""The experiment runner: jobs, backends (serial / worker processes / Ray) give the same records; report files."""

import dataclasses
import json

import pytest
from conftest import ROOT

from lecrop_torchrl.evaluation.experiments import jobs_for, run_jobs
from lecrop_torchrl.evaluation.report import aggregate, plot_sweep, write_outputs

SHORT = {"row_length": 15.0}


def _jobs(runs=2):
    return jobs_for("gap", root=str(ROOT), runs=runs, seed=5, overrides=SHORT, methods=["oracle"])


def test_jobs_alternate_direction_and_cycle_lanes():
    jobs = jobs_for("field", root=str(ROOT), runs=4, seed=0, overrides={"row_length": 5.0}, methods=["oracle", "crow"])
    assert len(jobs) == 8
    assert [j.direction for j in jobs[:4]] == [1, -1, 1, -1]
    assert len({j.lane for j in jobs[:3]}) == 3  # left border, centre, right border
    assert [j.seed for j in jobs[:4]] == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="experiment"):
        jobs_for("nope", root=str(ROOT), runs=1, seed=0)


def test_gap_runs_pool_both_stages_with_both_directions():
    """The paper pools its 15 gap runs over flowering and harvested: pairs of runs alternate the stage."""
    jobs = jobs_for("gap", root=str(ROOT), runs=15, seed=0, methods=["cfpp"])
    stages = [j.scenario.rsplit("/", 1)[-1] for j in jobs]
    assert stages[:4] == ["gap_row.yaml", "gap_row.yaml", "gap_row_harvested.yaml", "gap_row_harvested.yaml"]
    assert stages.count("gap_row.yaml") == 8 and stages.count("gap_row_harvested.yaml") == 7
    for name in set(stages):
        assert {j.direction for j, s in zip(jobs, stages, strict=True) if s == name} == {1, -1}


def test_agent_options_reach_only_the_lecropfollow_jobs_and_the_cache_key():
    import lecrop_torchrl.evaluation.experiments as ex

    jobs = jobs_for("gap", root=str(ROOT), runs=1, seed=0, methods=["cfpp", "lecropfollow_h1"], agent="x/best.pt",
                    agent_options={"choice": "mean"})
    assert [j.agent for j in jobs] == [None, "x/best.pt"]
    assert [j.options for j in jobs] == [(), (("choice", "mean"),)]
    assert "agent" not in ex._job_key(jobs[0]) and "options" not in ex._job_key(jobs[0])
    assert ex._job_key(jobs[1])["agent"] == "x/best.pt"
    assert ex._job_key(jobs[1])["options"] == [["choice", "mean"]]


def test_cache_key_names_the_elite_rule_a_lecropfollow_run_used():
    """The default rule is spelt out (a changed default re-runs); TD-MPC2's draw keeps the keys stored before."""
    import lecrop_torchrl.evaluation.experiments as ex
    from lecrop_torchrl.planning.lecropfollow import DEFAULT_CHOICE

    plain, gumbel = (jobs_for("gap", root=str(ROOT), runs=1, seed=0, methods=["lecropfollow"], agent_options=o)[0]
                     for o in (None, {"choice": "gumbel"}))
    assert ex._job_key(plain).get("options", []) == ([] if DEFAULT_CHOICE == "gumbel" else [["choice", DEFAULT_CHOICE]])
    assert "options" not in ex._job_key(gumbel)


def test_cache_key_follows_only_the_weights_a_job_reads(tmp_path):
    """A new agent changes the LeCropFollow jobs' keys and not CF++'s (backbone) or CROW's (no weights)."""
    import lecrop_torchrl.evaluation.experiments as ex

    a, b = tmp_path / "a.pt", tmp_path / "b.pt"
    a.write_bytes(b"one")
    b.write_bytes(b"two")
    keys = {}
    for agent in (a, b):
        jobs = jobs_for("gap", root=str(ROOT), runs=1, seed=0, methods=["cfpp", "crow", "lecropfollow"], agent=str(agent))
        keys[agent] = [ex._job_key(j)["weights"] for j in jobs]
        assert [p.name for p in ex.job_weights(jobs[2])][-1] == agent.name
    (cfpp_a, crow_a, lcf_a), (cfpp_b, crow_b, lcf_b) = keys[a], keys[b]
    assert cfpp_a == cfpp_b and crow_a == crow_b and lcf_a != lcf_b
    assert ex.job_weights(jobs[1]) == [] and cfpp_a != crow_a


def test_run_key_names_the_robot(monkeypatch):
    """A run driven by another robot (here another wheel-speed gain) is never re-used: its key differs."""
    import lecrop_torchrl.envs.crop_row as crop_row
    import lecrop_torchrl.evaluation.experiments as ex

    job = jobs_for("gap", root=str(ROOT), runs=1, seed=0, methods=["crow"])[0]
    before = ex._job_key(job)
    monkeypatch.setattr(crop_row, "SLIP_COMPENSATION", crop_row.SLIP_COMPENSATION + 0.1)
    after = ex._job_key(job)
    assert before["robot"] != after["robot"]
    assert {k: v for k, v in before.items() if k != "robot"} == {k: v for k, v in after.items() if k != "robot"}


def _strip(records):
    return [{k: v for k, v in r.items() if k not in ("path", "compute_s")} for r in records]  # timing differs


@pytest.mark.parametrize("method", ["crow", "cfpp_sampling"])
def test_a_run_does_not_depend_on_the_runs_its_process_drove_before(method):
    """The policy is built once per process; CROW's odometry and range noise and G2's sampled actions are drawn
    per episode, and a run must draw the same whether it is a worker's first job or its fifth."""
    from lecrop_torchrl.evaluation.experiments import _job_key, run_job

    perception = {"perception": "analytic"} if method == "cfpp_sampling" else {}
    first, other = jobs_for("field", root=str(ROOT), runs=2, seed=3, overrides={"row_length": 4.0},
                            methods=[method], **perception)
    a = run_job(first)
    run_job(other)
    again = run_job(first)
    assert a["path"] == again["path"] and _strip([a]) == _strip([again])
    assert _job_key(first)["noise"] == "per_run"  # runs stored before the noise restarted per run are not re-used


@pytest.mark.slow
def test_backends_agree_and_ray_runs_locally():
    jobs = _jobs()
    serial = run_jobs(jobs, backend="serial")
    process = run_jobs(jobs, backend="process", workers=2)
    assert _strip(serial) == _strip(process)
    ray = run_jobs(jobs, backend="ray", workers=2)
    assert _strip(ray) == _strip(serial)
    assert all(r["completed"] and r["collisions"] == 0 for r in serial)


def test_finished_runs_are_cached_and_reused(tmp_path, monkeypatch):
    """Each finished run is stored at once; a rerun (resume) only runs what is missing or changed."""
    import lecrop_torchrl.evaluation.experiments as ex

    jobs = _jobs(runs=3)
    calls = []
    monkeypatch.setattr(ex, "run_job", lambda job: calls.append(job.index) or {"index": job.index, "seed": job.seed})
    first = run_jobs(jobs, backend="serial", cache_dir=tmp_path)
    assert calls == [0, 1, 2] and len(list(tmp_path.glob("*.json"))) == 3
    (tmp_path / sorted(p.name for p in tmp_path.glob("*.json"))[1]).unlink()  # as if killed before run 1 ended
    changed = [jobs[0], jobs[1], dataclasses.replace(jobs[2], max_steps=123)]
    calls.clear()
    again = run_jobs(changed, backend="serial", cache_dir=tmp_path)
    assert calls == [1, 2] and again == first
    assert ex.cached_commits(tmp_path, jobs) == {"unknown": 3}  # stored without a commit
    run_jobs(jobs[:1], backend="serial", cache_dir=tmp_path / "c", commit="abc")
    assert ex.cached_commits(tmp_path / "c", jobs) == {"abc": 1}


def test_aggregate_and_outputs(tmp_path):
    """Constructed records -> success rates, Mann-Whitney, failure counts and every output file."""
    def rec(exp, method, i, col, clear, causes=()):
        return {"experiment": exp, "method": method, "index": i, "collisions": col, "max_dist_without_collision": clear,
                "completed": True, "direction": 1 if i % 2 == 0 else -1, "lane": 1, "row_length": 22.0,
                "scenario": "gap_row" if i // 2 % 2 == 0 else "gap_row_harvested",
                "failures": [{"x": 10.0, "cause": c} for c in causes], "path": []}

    records = [rec("field", "lecropfollow", i, i % 3, 20.0 + i) for i in range(6)]
    records += [rec("field", "cfpp", i, 2, 15.0, ["perception", "perception"]) for i in range(6)]
    records += [rec("harvested", "lecropfollow", i, (i + 1) % 3, 22.0 + i) for i in range(6)]
    records += [rec("gap", "cfpp", i, 1, 5.0, ["perception"]) for i in range(4)]
    records += [rec("gap", "lecropfollow", i, 0, 22.0) for i in range(3)] + [rec("gap", "lecropfollow", 3, 1, 9.0, ["other"])]
    m = aggregate(records, gap=(6.1, 14.8))
    assert m["gap"]["lecropfollow"]["success_rate"] == 0.75 and m["gap"]["cfpp"]["success_rate"] == 0.0
    assert m["gap"]["lecropfollow"]["success_by_scenario"] == {"gap_row": [2, 2], "gap_row_harvested": [1, 2]}
    assert m["gap"]["cfpp"]["failure_m_into_gap"][0] == pytest.approx(3.9)  # forward run: 10 - 6.1
    assert m["gap"]["cfpp"]["failure_m_into_gap"][1] == pytest.approx(10.0 - (22.0 - 14.8))  # reverse run
    assert 0 <= m["harvested"]["mannwhitney_collisions"]["p"] <= 1
    assert m["failures"]["per_method"]["cfpp"]["semantic"] == 16
    assert m["failures"]["per_method"]["lecropfollow"]["other"] == 1
    write_outputs(records, tmp_path, meta={"seed": 0, "commit": "x"}, gap=(6.1, 14.8))
    for name in ("report.md", "metrics.json", "field.csv", "gap.csv", "harvested.csv", "field_runs.csv",
                 "failures.csv", "field.png", "gap.png", "failures.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert set(data["metrics"]) == {"field", "harvested", "gap", "failures"}
    assert "Mann–Whitney" in (tmp_path / "report.md").read_text()
    assert "gap_row_harvested 1/2" in (tmp_path / "report.md").read_text()
    assert "successes_gap_row_harvested" in (tmp_path / "gap.csv").read_text()


@pytest.mark.slow
def test_evaluate_recipe_reduced(tmp_path):
    """evaluate.py experiment=all with one short run per method writes the report; same seed, same metrics."""
    import subprocess
    import sys

    def run(out):
        args = [sys.executable, str(ROOT / "recipes" / "evaluate.py"), "experiment=all", f"out_dir={out}",
                "runs.field=1", "runs.harvested=1", "runs.gap=1", "+overrides.row_length=15",
                "+methods.field=[crow,lecropfollow]", "+methods.gap=[cfpp,lecropfollow_prior]", "workers=2"]
        proc = subprocess.run(args, capture_output=True, text=True, timeout=900, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr[-3000:]
        return json.loads((out / "metrics.json").read_text())

    a = run(tmp_path / "a")
    assert set(a["metrics"]) == {"field", "harvested", "gap", "failures"}
    assert set(a["metrics"]["gap"]) == {"cfpp", "lecropfollow_prior"}
    for name in ("report.md", "field.csv", "gap.csv", "field_runs.csv", "gap.png"):
        assert (tmp_path / "a" / name).exists(), name
    assert len(list((tmp_path / "a" / "runs").glob("*.json"))) == 5  # each finished run, for a resume
    assert "worker-min over 5 timed runs" in (tmp_path / "a" / "report.md").read_text()
    b = run(tmp_path / "b")  # a fresh out_dir: nothing cached, every run again
    assert a["metrics"] == b["metrics"]


def test_plot_sweep_exact_intervals(tmp_path):
    """Success per method against a swept value, with Clopper-Pearson intervals (15/15 -> [0.782, 1])."""
    def out_dir(name, successes):
        d = tmp_path / name
        d.mkdir()
        gap = {m: {"runs": 15, "success_rate": k / 15} for m, k in successes.items()}
        (d / "metrics.json").write_text(json.dumps({"metrics": {"gap": gap}}))
        return d

    rows = plot_sweep([(0.9, out_dir("b", {"cfpp": 0, "lecropfollow": 8})), (0.5, out_dir("a", {"cfpp": 15,
                       "lecropfollow": 15}))], tmp_path / "sweep_p0.5", xlabel="p")
    assert [(r["value"], r["method"], r["successes"]) for r in rows] == [
        (0.5, "cfpp", 15), (0.5, "lecropfollow", 15), (0.9, "cfpp", 0), (0.9, "lecropfollow", 8)]
    assert rows[0]["ci_low"] == pytest.approx(0.025 ** (1 / 15), abs=1e-4) and rows[0]["ci_high"] == 1.0
    assert rows[2]["ci_low"] == 0.0 and rows[2]["ci_high"] == pytest.approx(1 - 0.025 ** (1 / 15), abs=1e-4)
    assert (tmp_path / "sweep_p0.5.png").stat().st_size > 0 and "ci_low" in (tmp_path / "sweep_p0.5.csv").read_text()
    only = plot_sweep([(0.9, tmp_path / "b")], tmp_path / "only", xlabel="p", methods=["lecropfollow"])
    assert [r["method"] for r in only] == ["lecropfollow"]
    with pytest.raises(FileNotFoundError, match="metrics.json"):
        plot_sweep([(0.1, tmp_path / "missing")], tmp_path / "x", xlabel="p")


def test_fisher_exact_known_answers_and_sidedness():
    """Fisher's exact test on tables with hand-computed p: one-sided P(X >= 3) of a hypergeometric
    (N=6, K=3 successes, n=3 in A) is 1 / C(6, 3) = 0.05; two-sided adds the equally extreme 0 / 3 table."""
    from lecrop_torchrl.evaluation.stats import fisher_exact

    one = fisher_exact(3, 3, 0, 3, alternative="greater")
    assert one["p_value"] == pytest.approx(1 / 20) and one["sidedness"] == "one-sided"
    assert fisher_exact(3, 3, 0, 3, alternative="two-sided")["p_value"] == pytest.approx(2 / 20)
    assert fisher_exact(3, 3, 0, 3, alternative="less")["p_value"] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="alternative='sideways'"):
        fisher_exact(1, 2, 1, 2, alternative="sideways")
    with pytest.raises(ValueError, match="5 successes of 3 runs"):
        fisher_exact(5, 3, 1, 2, alternative="greater")


def test_mann_whitney_known_answers_and_sidedness():
    """Fully separated samples of 3 and 3: U = 9 for the larger, and the exact one-sided p is the chance that the
    three largest of six ranks fall in A, 1 / C(6, 3) = 0.05; two-sided doubles it."""
    from lecrop_torchrl.evaluation.stats import mann_whitney

    one = mann_whitney([4, 5, 6], [1, 2, 3], alternative="greater")
    assert one["U"] == 9 and one["p_value"] == pytest.approx(1 / 20) and one["sidedness"] == "one-sided"
    assert mann_whitney([4, 5, 6], [1, 2, 3], alternative="two-sided")["p_value"] == pytest.approx(2 / 20)
    assert mann_whitney([4, 5, 6], [1, 2, 3], alternative="less")["p_value"] == pytest.approx(1.0)
    assert mann_whitney([0, 0], [0, 0], alternative="greater")["p_value"] == 1.0  # all equal: no evidence
    with pytest.raises(ValueError, match="two non-empty samples"):
        mann_whitney([], [1], alternative="greater")


def test_compare_success_pools_navigate_summaries(tmp_path):
    """Successes are runs without a collision, pooled over files; inputs are recorded with their digest."""
    import json

    from lecrop_torchrl.evaluation.stats import compare_success

    def summary(name, method, collisions):
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps({"method": method, "scenario": "gap_row", "seed": 0,
                                    "runs": [{"collisions": c} for c in collisions]}))
        return path

    a = [summary("a1", "lecropfollow", [0, 0, 1]), summary("a2", "lecropfollow", [0])]
    b = [summary("b1", "cfpp", [1, 2, 0, 3])]
    out = compare_success(a, b, alternative="greater")
    assert (out["a"]["successes"], out["a"]["runs"], out["b"]["successes"], out["b"]["runs"]) == (3, 4, 1, 4)
    assert out["test"]["table"] == [[3, 1], [1, 3]] and len(out["a"]["inputs"]) == 2
    assert out["test"]["p_value"] == pytest.approx(17 / 70)  # P(X >= 3), hypergeometric N=8, K=4, n=4
    with pytest.raises(ValueError, match="one method"):
        compare_success(a + b, b, alternative="greater")


def test_compare_in_report_reads_the_runs_and_names_a_missing_method(tmp_path):
    """Successes are the runs without a collision of that experiment and method; a method the report lacks is named
    with those it has; the CLI recipe writes the comparison."""
    import json
    import subprocess
    import sys

    from lecrop_torchrl.evaluation.stats import compare_in_report

    runs = ([{"experiment": "gap", "method": "a", "collisions": 0}] * 3 + [{"experiment": "gap", "method": "b", "collisions": 2}] * 3
            + [{"experiment": "field", "method": "a", "collisions": 9}])
    path = tmp_path / "metrics.json"
    path.write_text(json.dumps({"runs": runs}))
    r = compare_in_report(path, experiment="gap", a="a", b="b", measure="success", alternative="greater")
    assert r["test"]["table"] == [[3, 0], [0, 3]] and r["test"]["p_value"] == pytest.approx(1 / 20)
    assert r["a"]["per_run_collisions"] == [0, 0, 0]  # the field run of "a" is not in the gap's sample
    with pytest.raises(ValueError, match=r"no gap runs of 'c'; the report has \['a', 'b'\]"):
        compare_in_report(path, experiment="gap", a="c", b="b", measure="success", alternative="greater")
    out = tmp_path / "out.json"
    done = subprocess.run([sys.executable, str(ROOT / "recipes/compare_report.py"), f"metrics={path}",
                           "tests=[{experiment: gap, a: b, b: a, measure: collisions, alternative: greater}]", f"out={out}"],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    test = json.loads(out.read_text())["comparisons"][0]["test"]
    assert test["U"] == 9 and test["p_value"] < 0.05  # every "b" run collided more; ties: the normal approximation
