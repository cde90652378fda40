"""The Python module against the command line: the same trials give the
same files byte for byte, journals pass between the two both ways, and bad
input raises the documented exception."""

import csv
import math
import threading
import time
import tomllib
import warnings

import numpy as np
import pytest

import vbo
from conftest import REPO

FIG1 = REPO / "scenarios" / "fig1-synthetic-vbo.toml"

# Trials run by hand: two parameters, an ordering constraint, a short
# random phase, then EI; small restarts keep the fits quick.
EXTERNAL = """
name = "by-hand"
[objective]
kind = "external"
[[parameters]]
name = "a"
low = -1.0
high = 1.0
[[parameters]]
name = "b"
low = 0.0
high = 2.0
[[constraints]]
a = { a = 1.0, b = -1.0 }
b = 0.0
[surrogate]
kind = "vhgp"
restarts = 2
[[phases]]
kind = "random"
count = 3
[[phases]]
kind = "ei"
count = 10
xi = 1.0
epsilon = 0.0
[acquisition]
restarts = 4
nodes = 20
"""


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def cost(params):
    return (params["a"] - 0.2) ** 2 + 0.5 * (params["b"] - 1.0) ** 2


def suggested(cli, scenario, data, seed):
    """`vbo suggest`'s policy, by parameter name."""
    out = cli("suggest", "--scenario", scenario, "--data", data, "--seed", seed)
    header, row = [line.split(",") for line in out.strip().splitlines()[-2:]]
    return {k: float(v) for k, v in zip(header, row) if k in ("a", "b")}


@pytest.fixture
def external(tmp_path):
    path = tmp_path / "by-hand.toml"
    path.write_text(EXTERNAL)
    return path


def test_fig1_ask_tell_reproduces_the_cli_run_byte_for_byte(tmp_path, cli):
    seed = 7
    run = tmp_path / "run"
    cli("run", FIG1, "--seed", seed, "--out", run)
    mine = tmp_path / "python"
    mine.mkdir()
    opt = vbo.Optimizer.from_scenario(FIG1, journal=mine / "evaluations.csv", seed=seed)
    for row in rows(run / "evaluations.csv"):
        params = opt.ask()
        assert params == {"x": float(row["x"])}
        assert opt.last_phase == row["phase"]
        opt.tell(params, float(row["cost"]))
    kappas = tomllib.loads(FIG1.read_text())["report"]["kappas"]
    chosen = opt.select(kappas, out=mine / "selections.csv")

    for name in ("evaluations.csv", "selections.csv"):
        assert (mine / name).read_bytes() == (run / name).read_bytes(), name
    for s, row in zip(chosen, rows(run / "selections.csv")):
        assert s["kappa"] == float(row["kappa"])
        assert s["params"] == {"x": float(row["x"])}
        assert (s["mean"], s["std"]) == (float(row["mean"]), float(row["std"]))


def test_a_journal_started_in_python_continues_with_the_cli(tmp_path, cli, external):
    data = tmp_path / "evaluations.csv"
    opt = vbo.Optimizer.from_scenario(external, journal=data, seed=5)
    for _ in range(4):  # three random trials and one EI trial
        params = opt.ask()
        opt.tell(params, cost(params))
    assert [r["phase"] for r in rows(data)] == ["random"] * 3 + ["ei"]

    nxt = suggested(cli, external, data, 5)
    assert opt.ask() == nxt
    cli("observe", "--scenario", external, "--data", data,
        "--at", f"{nxt['a']},{nxt['b']}", "--cost", cost(nxt))
    cli("observe", "--scenario", external, "--data", data,
        "--at", "0.1,0.9", "--failed", "the rig faulted")

    # The same optimizer picks up the two trials the CLI added...
    assert opt.ask() == suggested(cli, external, data, 5)
    assert opt.trials == 6
    # ...and so does a new one.
    again = vbo.Optimizer.from_scenario(external, journal=data, seed=5)
    assert again.trials == 6
    assert again.ask() == opt.ask()


def test_a_journal_started_by_the_cli_continues_in_python(tmp_path, cli, external):
    data = tmp_path / "evaluations.csv"
    for at in ("-0.5,0.5", "0.0,1.5", "0.5,1.0"):
        a, b = map(float, at.split(","))
        cli("observe", "--scenario", external, "--data", data,
            "--at", at, "--cost", cost({"a": a, "b": b}))
    opt = vbo.Optimizer.from_scenario(external, journal=data, seed=2)
    assert opt.trials == 3
    params = opt.ask()
    assert opt.last_phase == "ei"
    assert params == suggested(cli, external, data, 2)
    opt.tell(params, cost(params))
    last = rows(data)[-1]
    assert (last["iteration"], last["phase"]) == ("4", "ei")
    assert {k: float(last[k]) for k in ("a", "b")} == params
    # A policy other than the suggestion is recorded as run by hand.
    opt.fail({"a": 0.0, "b": 0.5}, "fell over")
    last = rows(data)[-1]
    assert (last["phase"], last["cost"], last["failure"]) == ("manual", "", "fell over")
    assert opt.ask() == suggested(cli, external, data, 2)


def test_ask_n_hands_out_spread_policies_told_in_any_order(tmp_path, cli, external):
    data = tmp_path / "evaluations.csv"
    opt = vbo.Optimizer.from_scenario(external, journal=data, seed=3)
    for _ in range(5):  # three random trials and two EI trials
        params = opt.ask()
        opt.tell(params, cost(params))
    twin = tmp_path / "twin.csv"
    twin.write_bytes(data.read_bytes())

    batch = opt.ask(4)
    assert len(batch) == 4 and opt.pending == batch
    # The command line hands out the same four for the same journal and seed.
    out = cli("suggest", "--scenario", external, "--data", twin, "--seed", 3, "--count", 4)
    header, *lines = [line.split(",") for line in out.strip().splitlines()]
    assert [r[0] for r in lines] == ["6", "7", "8", "9"]
    assert [{k: float(v) for k, v in zip(header, r) if k in ("a", "b")} for r in lines] == batch
    for i, p in enumerate(batch):
        assert -1.0 <= p["a"] <= 1.0 and 0.0 <= p["b"] <= 2.0 and p["a"] <= p["b"] + 1e-9
        for q in batch[:i]:
            assert math.dist((p["a"], p["b"]), (q["a"], q["b"])) > 1e-3, batch

    # Told out of order, one failed: each closes its own pending trial and
    # is recorded with the phase it was handed out with.
    for k, i in enumerate([2, 0, 3, 1]):
        if k == 2:
            opt.fail(batch[i], "fell over")
        else:
            opt.tell(batch[i], cost(batch[i]))
        assert len(opt.pending) == 3 - k
        last = rows(data)[-1]
        assert last["iteration"] == str(6 + k) and last["phase"] == "ei"
        assert {n: float(last[n]) for n in ("a", "b")} == batch[i]
    assert opt.trials == 9
    assert opt.ask() == suggested(cli, external, data, 3)


def test_bad_input_raises_the_documented_exception(tmp_path, external):
    data = tmp_path / "evaluations.csv"
    opt = vbo.Optimizer.from_scenario(external, journal=data, seed=1)
    params = opt.ask()
    with pytest.raises(ValueError, match="the cost NaN is not a finite number"):
        opt.tell(params, math.nan)
    with pytest.raises(ValueError, match=r"a = 3.0 is outside \[-1.0, 1.0\]"):
        opt.tell({"a": 3.0, "b": 1.0}, 1.0)
    with pytest.raises(ValueError, match="violates constraint 0"):
        opt.tell({"a": 1.0, "b": 0.0}, 1.0)
    with pytest.raises(ValueError, match='unknown parameter "c"'):
        opt.tell({"a": 0.0, "b": 1.0, "c": 2.0}, 1.0)
    with pytest.raises(ValueError, match='parameter "b" is missing'):
        opt.tell({"a": 0.0}, 1.0)
    assert opt.trials == 0 and not data.exists()
    opt.tell(params, 1.0)
    with pytest.raises(ValueError, match="need at least 2 training points, got 1"):
        opt.select([1.0])
    opt.tell(opt.ask(), 2.0)
    with pytest.raises(ValueError, match="κ = 1000.0 is outside"):
        opt.select([1000.0])

    unreadable = tmp_path / "a-folder"
    unreadable.mkdir()
    with pytest.raises(OSError):
        vbo.Optimizer.from_scenario(external, journal=unreadable)
    with pytest.raises(FileNotFoundError, match="cannot read scenario"):
        vbo.Optimizer.from_scenario(tmp_path / "missing.toml")
    with pytest.raises(ValueError, match="the header is"):
        vbo.Optimizer({"gain": (0.0, 1.0)}, phases=[("random", 2)], journal=data)
    with pytest.raises(OSError, match="cannot read or write"):
        vbo.Model.load(tmp_path / "missing.json")
    with pytest.raises(ValueError, match="is not a valid model file"):
        vbo.Model.load(external)

    box = {"x": (0.0, 1.0)}
    with pytest.raises(ValueError, match="low .* must be below high"):
        vbo.Optimizer({"x": (1.0, 0.0)}, phases=[("random", 2)])
    with pytest.raises(ValueError, match="the first phase must be `random`"):
        vbo.Optimizer(box, phases=[("ei", 2)])
    with pytest.raises(ValueError, match=r"`phases\[1\].kappa`: is required"):
        vbo.Optimizer(box, phases=[("random", 2), ("cb", 2)])
    with pytest.raises(ValueError, match=r"`phases\[1\].xi0`: does not apply"):
        vbo.Optimizer(box, phases=[("random", 2), ("ei", 2, {"xi0": 1.0})])
    with pytest.raises(ValueError, match="unknown phase kind"):
        vbo.Optimizer(box, phases=[("random", 2), ("grid", 2)])
    with pytest.raises(ValueError, match='unknown surrogate "tree"'):
        vbo.Optimizer(box, phases=[("random", 2)], surrogate="tree")
    with pytest.raises(ValueError, match="unknown parameter"):
        vbo.Optimizer(box, phases=[("random", 2)], constraints=[({"y": 1.0}, 0.5)])


def test_the_model_predicts_saves_and_loads(tmp_path):
    opt = vbo.Optimizer(
        {"gain": (0.0, 1.0), "damping": (0.0, 2.0)},
        constraints=[({"gain": 1.0, "damping": -1.0}, 0.0)],
        phases=[("random", 8), ("ei", 2, {"xi": 0.5, "epsilon": 0.25}), ("cb", 1, {"kappa": 2.0})],
        surrogate="gp",
        seed=3,
    )
    for _ in range(11):
        p = opt.ask()
        assert p["gain"] <= p["damping"] + 1e-9
        opt.tell(p, (p["gain"] - 0.4) ** 2 + (p["damping"] - 1.0) ** 2)
    assert opt.last_phase == "cb"
    model = opt.model()
    assert (model.surrogate, model.parameters, len(model)) == ("gp", ["gain", "damping"], 11)
    x = np.array([[0.1, 0.5], [0.4, 1.0], [0.9, 1.9]])
    p = model.predict(x)
    assert set(p) == {"mean", "std", "noise_std", "latent_std"}
    assert all(v.shape == (3,) and v.dtype == np.float64 for v in p.values())
    np.testing.assert_allclose(p["std"] ** 2, p["noise_std"] ** 2 + p["latent_std"] ** 2)
    model.save(tmp_path / "model.json")
    loaded = vbo.Model.load(tmp_path / "model.json")
    np.testing.assert_array_equal(loaded.predict(x.tolist())["mean"], p["mean"])
    with pytest.raises(ValueError, match="a point has 1 values but the model has 2"):
        model.predict(np.zeros((2, 1)))
    chosen = opt.select([2.0, -2.0], model=loaded)
    assert [c["kappa"] for c in chosen] == [2.0, -2.0]
    assert chosen == opt.select([2.0, -2.0])


def test_fits_release_the_gil():
    # The paper's restarts on Hartmann-3: a fit and seven maximizations.
    opt = vbo.Optimizer.from_scenario(REPO / "scenarios" / "hartmann3-vbo.toml", seed=4)
    for _ in range(15):
        params = opt.ask()
        opt.tell(params, sum((v - 0.5) ** 2 for v in params.values()))
    worker = threading.Thread(target=opt.select, args=([-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0],))
    start = last = time.perf_counter()
    gap = 0.0
    worker.start()
    while worker.is_alive():
        now = time.perf_counter()
        gap, last = max(gap, now - last), now
    took = time.perf_counter() - start
    worker.join()
    # Holding the GIL, the selection would stop this loop for all its time
    # (as `list.sort` of a few million floats does).
    assert gap < took / 2, (gap, took)


def test_the_vbo_plus_preset_runs_the_ei_phase_as_the_risk_ei():
    box = {"x": (0.0, 1.0)}
    plus = vbo.Optimizer(box, phases=[("random", 3), ("ei", 2)], preset="vbo-plus", seed=3)
    plain = vbo.Optimizer(box, phases=[("random", 3), ("ei", 2)], seed=3)
    phases = []
    for _ in range(5):
        params = plus.ask()
        phases.append(plus.last_phase)
        plus.tell(params, (params["x"] - 0.3) ** 2)
        if len(phases) <= 3:
            # The random trials are the paper's: the preset leaves them be.
            assert plain.ask() == params
            plain.tell(params, (params["x"] - 0.3) ** 2)
    assert phases == ["random"] * 3 + ["risk_ei"] * 2
    with pytest.raises(ValueError, match='unknown preset "plus"'):
        vbo.Optimizer(box, phases=[("random", 2)], preset="plus")


MIXTURE_BATCH = """
name = "mixture-batch"

[objective]
kind = "two_minima"

[[parameters]]
name = "x"
low = 0.0
high = 1.0

[surrogate]
kind = "vhgp"
restarts = 3
failures = "mixture"

[[phases]]
kind = "random"
count = 10

[[phases]]
kind = "ei"
count = 10
xi = 0.1
epsilon = 0.0

[acquisition]
restarts = 5

[failures]
policy = "penalty"
penalty = 3.0
"""


def test_a_batch_on_a_mixture_scenario_spreads_its_members_without_a_warning(tmp_path):
    path = tmp_path / "mixture.toml"
    path.write_text(MIXTURE_BATCH, encoding="utf-8")
    opt = vbo.Optimizer.from_scenario(path, seed=3)
    fell = 0
    for _ in range(10):
        params = opt.ask()
        if params["x"] > 0.6:
            opt.fail(params, "fell")
            fell += 1
        else:
            opt.tell(params, (params["x"] - 0.3) ** 2)
    # Both parts of the mixture have trials to learn from.
    assert 1 <= fell <= 8
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        batch = opt.ask(3)
    # Trials 11-13: the EI phase (no ε coin), on the mixture.
    assert opt.trials == 10
    assert opt.last_phase == "ei"
    xs = [p["x"] for p in batch]
    assert len(set(xs)) == 3, xs
    assert all(0.0 <= x <= 1.0 for x in xs), xs
