"""The bookkeeping of one training run, shared by the pose network (:mod:`reartnocs.train`) and
the detector (:mod:`reartnocs.detector`): the seeded start, the state saved at ``out/last.pt``
and resumed from it, an optimiser step with the running means of the loss terms, and the
wall-clock budget. The batches, the losses and the schedules stay with each network."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path

import torch

from reart_data.errors import InputError
from reart_data.io import atomic_path


def save_checkpoint(path: str | Path, state: dict) -> None:
    """``torch.save`` to a temporary file beside ``path``, then rename (never a half-written file)."""
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def start_run(out: str | Path, threads: int, seed: int) -> Path:
    """Make ``out``, set torch's thread count (``threads > 0``) and seed torch; call it before the
    network is built, so that its initial weights follow from ``seed``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if threads > 0:
        torch.set_num_threads(threads)
    torch.manual_seed(seed)
    return out


class TrainingRun:
    """A network, its optimiser and the checkpoint ``state`` (a dict with at least ``seconds``,
    the training time in s so far), saved as ``out/last.pt`` with the weights, the optimiser and
    torch's RNG state."""

    def __init__(self, out: Path, model: torch.nn.Module, opt: torch.optim.Optimizer, state: dict):
        self.last = Path(out) / "last.pt"
        self.model, self.opt, self.state = model, opt, state
        self._sums: dict[str, float] = {}
        self._n = 0
        self._start = time.monotonic() - state["seconds"]

    def resume(self, load: Callable[[Path], dict], same: Callable[[dict], bool], what: str,
               keep: Sequence[str]) -> dict | None:
        """Load ``last.pt`` when it exists and ``same(old)`` (else refuse: another network writes
        this folder); restore weights, optimiser and RNG and copy the ``keep`` entries of its state.
        Returns the old state, or None when there was none."""
        if not self.last.is_file():
            return None
        old = load(self.last)
        if not same(old):
            raise InputError(f"the checkpoint's {what} differs from the config's: use another 'out' or "
                             "--restart", self.last)
        self.model.load_state_dict(old["model"])
        self.opt.load_state_dict(old["optimizer"])
        torch.set_rng_state(old["torch_rng"])
        for k in keep:
            self.state[k] = old[k]
        self._start = time.monotonic() - self.state["seconds"]
        return old

    def set_lr(self, lr: float) -> None:
        for g in self.opt.param_groups:
            g["lr"] = lr

    def step(self, total: torch.Tensor, terms: dict[str, float]) -> dict[str, float]:
        """Back-propagate ``total`` and step the optimiser; add ``terms`` (and ``total``) to the
        running sums; update ``state['seconds']``. Returns the terms with ``total``."""
        self.opt.zero_grad(set_to_none=True)
        total.backward()
        self.opt.step()
        terms["total"] = float(total.detach())
        for k, v in terms.items():
            self._sums[k] = self._sums.get(k, 0.0) + v
        self._n += 1
        self.state["seconds"] = time.monotonic() - self._start
        return terms

    def take_means(self) -> tuple[int, dict[str, float]]:
        """The number of steps since the last call and the mean of each term over them; resets."""
        n, sums = self._n, self._sums
        self._sums, self._n = {}, 0
        return n, {k: v / max(n, 1) for k, v in sums.items()}

    def out_of_time(self, max_minutes: float) -> bool:
        """Whether a budget of ``max_minutes`` (0: none) is spent."""
        return bool(max_minutes) and self.state["seconds"] > 60 * max_minutes

    def checkpoint(self) -> None:
        self.state.update(model=self.model.state_dict(), optimizer=self.opt.state_dict(),
                          torch_rng=torch.get_rng_state())
        save_checkpoint(self.last, self.state)

    def summary(self) -> dict:
        """The state without weights, optimiser and RNG."""
        return {k: v for k, v in self.state.items() if k not in ("model", "optimizer", "torch_rng")}
