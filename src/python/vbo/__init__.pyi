"""Type stubs of the `vbo` module (the Rust extension `vbo._vbo`)."""

from collections.abc import Mapping, Sequence
from os import PathLike
from pathlib import Path
from typing import Literal, TypedDict, Union, overload

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, PathLike[str]]
PhaseKind = Literal["random", "ei", "cb", "randomized_cb", "eri", "risk_ei"]
Phase = Union[
    tuple[PhaseKind, int],
    tuple[PhaseKind, int, Mapping[str, float]],
]

class Selection(TypedDict):
    """One risk-sensitive choice: the policy minimizing mean + κ·std."""

    kappa: float
    params: dict[str, float]
    mean: float
    std: float

class Prediction(TypedDict):
    """`Model.predict`'s columns, each a float64 array of length n."""

    mean: npt.NDArray[np.float64]
    std: npt.NDArray[np.float64]
    noise_std: npt.NDArray[np.float64]
    latent_std: npt.NDArray[np.float64]

class Model:
    """A fitted surrogate, saved as the command line's `model.json`."""

    @staticmethod
    def load(path: _Path) -> Model:
        """Reads a `model.json`.

        Raises `OSError` if the file cannot be read, `ValueError` if it is
        not a model file.
        """
    def save(self, path: _Path) -> None:
        """Writes the model as `model.json` (raises `OSError`)."""
    def predict(self, x: npt.ArrayLike) -> Prediction:
        """The predictive cost distribution at each row of `x`, shape (n, d).

        `std` is the predictive std (noise and model uncertainty together),
        `noise_std` the noise's, `latent_std` the model's uncertainty about
        the mean; `std² = noise_std² + latent_std²`. Raises `ValueError`
        when a row does not have one value per parameter.
        """
    @property
    def parameters(self) -> list[str]:
        """The parameter names, in the columns' order."""
    @property
    def bounds(self) -> list[tuple[float, float]]:
        """Each parameter's box, (low, high)."""
    @property
    def surrogate(self) -> Literal["vhgp", "gp"]:
        """`"vhgp"` (VBO) or `"gp"` (standard BO)."""
    def __len__(self) -> int:
        """The number of trials the model learnt from."""

class Optimizer:
    """Variational Bayesian Optimization, one trial at a time.

    `ask()` for a policy, run it, `tell()` its cost (or `fail()` it), and
    at any point `select()` risk-averse (κ > 0), neutral (κ = 0) or
    risk-seeking (κ < 0) policies with no new trials.

    With a `journal` path the trials live in the command line's crash-safe
    `evaluations.csv`: an existing journal is continued, each trial is
    appended and fsync'd before `tell` returns, and trials `vbo observe`
    adds meanwhile are picked up. Suggestions depend only on the seed and
    the trials before them, so the same journal and seed give the same
    suggestion here and from `vbo suggest --seed`.

    The seed defaults to 0 here but to 1 on the command line (`vbo
    suggest`, `observe`, `run`, `select --scenario`). The journal does not
    record it, so nothing warns when the two differ: the suggestions are
    simply other ones, and `vbo observe` records a policy `ask()` gave as
    `manual` (with a note on stderr), because it is not the suggestion it
    recomputes for that slot. Pass the same seed on both sides (`seed=1`
    here, or `--seed 0` there).

    Errors raise `ValueError` (input refused: settings, a policy outside
    the box or with unknown names, a non-finite cost, a journal of other
    parameters), `OSError` (a file cannot be read or written, the folder
    is locked by a run) or `RuntimeError` (a fit or a maximization
    failed), with the command line's message. Fits and acquisition
    maximizations release the GIL.
    """

    def __init__(
        self,
        parameters: Mapping[str, tuple[float, float]],
        *,
        phases: Sequence[Phase],
        constraints: Sequence[tuple[Mapping[str, float], float]] = ...,
        surrogate: Literal["vhgp", "gp"] = "vhgp",
        preset: Literal["none", "vbo-plus"] = "none",
        seed: int = 0,
        journal: _Path | None = None,
    ) -> None:
        """An optimizer over the box `parameters` (name: (low, high)).

        `constraints`: `({"a": 1.0, "b": -1.0}, 0.0)` means a − b ≤ 0.
        `phases`: the schedule, starting with `("random", n)`; options:
        `("ei", n, {"xi": 1.0, "epsilon": 0.0})` (the defaults),
        `("cb", n, {"kappa": 2.0})`, `("randomized_cb", n)`,
        `("eri", n, {"kappa": 1.0, "xi0": 0.0})`,
        `("risk_ei", n, {"kappa": 1.5, "xi": 1.0, "epsilon": 0.0})`. After the
        last phase the optimizer goes on with it. `preset="vbo-plus"` runs
        the schedule with what the comparison study found to help beyond
        the paper (the flat-fit guard, and every `ei` phase as `risk_ei` at
        κ = 1.5; STUDY.md). The surrogate and acquisition use the
        paper's settings (10 and 25 restarts, 80 Gauss-Hermite nodes); a
        failed trial is left out of the model. For other settings use a
        scenario file and `from_scenario`. `seed` (default 0; the command
        line's `--seed` defaults to 1): see the class docstring.
        """
    @staticmethod
    def from_scenario(
        path: _Path, journal: _Path | None = None, seed: int = 0
    ) -> Optimizer:
        """An optimizer with a scenario file's settings (parameters,
        constraints, surrogate, phases, acquisition, failure policy). Its
        objective is not run: you run the trials. `seed` defaults to 0,
        the command line's `--seed` to 1 (see the class docstring)."""
    @overload
    def ask(self, n: None = None) -> dict[str, float]:
        """The next policy to try, by parameter name (fits the surrogate
        and maximizes the acquisition for model-based phases)."""
    @overload
    def ask(self, n: int) -> list[dict[str, float]]:
        """`n` policies to run at once, as a list. They stay `pending`
        until `tell` (or `fail`) records each, in any order; while trials
        are pending, the next `ask` believes them (each counts as a trial
        that returned the model's predicted mean, and EI avoids it), so the
        policies spread instead of piling up. On a scenario with
        `failures = "mixture"` the members search the failure mixture, its
        cost model believing the pending trials."""
    def tell(self, params: Mapping[str, float], cost: float) -> None:
        """Records the cost of a trial of `params`.

        Raises `ValueError` for a non-finite cost, a policy outside the box
        or the constraints, or an unknown or missing parameter name; the
        trial is then not recorded.
        """
    def fail(self, params: Mapping[str, float], reason: str) -> None:
        """Records a trial of `params` that produced no cost, and why; it is
        handled per the failure policy (left out of the model, retried, or
        given the penalty cost)."""
    def select(
        self,
        kappas: Sequence[float],
        model: Model | None = None,
        out: _Path | None = None,
    ) -> list[Selection]:
        """For each κ (|κ| ≤ 100), the policy minimizing mean + κ·std on
        `model` (by default the surrogate fitted to every trial so far);
        with `out`, also written there as `selections.csv`, as `vbo run`
        writes it."""
    def model(self) -> Model:
        """The surrogate fitted to every trial so far."""
    @property
    def last_phase(self) -> str | None:
        """The phase of the latest `ask()` (of its last policy, for
        `ask(n)`): `random`, `ei`, `cb`, `randomized_cb`, `eri`, `risk_ei`
        or `retry`; None before the first."""
    @property
    def trials(self) -> int:
        """The trials recorded so far, failed ones included."""
    @property
    def parameters(self) -> list[str]:
        """The parameter names, in the box's order."""
    @property
    def pending(self) -> list[dict[str, float]]:
        """The policies `ask(n)` handed out and not yet told, by parameter
        name, in the order they were handed out."""
    @property
    def seed(self) -> int:
        """The seed the suggestions' random streams derive from (default 0;
        the command line's `--seed` defaults to 1, and the journal does not
        record it: see the class docstring)."""
    @property
    def journal(self) -> Path | None:
        """The journal's path, if the trials are kept in one."""
