"""One training run: the program a W&B sweep agent calls (``program:`` of ``recipes/sweeps/*.yaml``).

The sweep files run two ways with the same meaning: ``rfrl sweep FILE`` batches their runs
in vectorised envs here or on Ray; ``wandb sweep FILE`` + ``wandb agent ID`` runs this
script once a run, with the run's parameters in the forms the agent writes
(``--history_length=3``, ``--track=True``, ``--total_steps=None``).

    python recipes/train_run.py --env=maze-11x11 --method=msr --history_length=3 --max_steps=600 \
        --episodes=300 --total_steps=20000 --seed=7 [--store=rfrl-results.sqlite] [--track=False]
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

from rfrl.experiment import run_batch
from rfrl.results_store import ResultsStore
from rfrl.sweeps import RunArgs, parse_args
from rfrl.sweeps.run_args import RUN_FIELDS
from rfrl.sweeps.tracking import log_run


@dataclass(frozen=True)
class Args(RunArgs):
    """A run's arguments (every field of :class:`rfrl.sweeps.RunArgs`), plus where it goes."""

    track: bool = True
    """log the run to W&B (inside a W&B sweep: the agent's run)"""
    wandb_mode: str | None = None
    """online, offline or disabled (default: W&B's own, e.g. $WANDB_MODE)"""
    project: str = "rfrl"
    """the W&B project (the agent's sweep decides it under an agent)"""
    store: str | None = None
    """a results store: a stored run is not recomputed, a new one is added"""


if __name__ == "__main__":
    args = parse_args(Args, description=__doc__)
    run_args = RunArgs(**{name: getattr(args, name) for name in RUN_FIELDS})
    config, seed = run_args.store_config(), run_args.seed
    tag = f"sweep:{os.environ.get('WANDB_SWEEP_ID', 'train_run')}"

    # -- the run: from the store when it holds it, else trained ------------------------------
    store = ResultsStore(args.store) if args.store else None
    stored = store.get(config, seed) if store is not None else None
    if stored is not None:
        record, curve = stored
    else:
        result = run_batch(run_args.env, [run_args.spec()], episodes=run_args.episodes, max_total_steps=run_args.total_steps)
        record, curve = result.records[0], result.curves[0].numpy()
    if store is not None:
        store.put_many(tag, [(config, seed, record, curve)])  # a stored run only gains the tag
        store.close()

    # -- W&B: the curves at each episode, the record as the summary --------------------------
    if args.track:
        import wandb

        run = wandb.init(
            project=args.project, mode=args.wandb_mode, job_type="sweep-run",
            config={**run_args.config(), "config_hash": ResultsStore.config_hash(config)},
            settings={"silent": True, "console": "off", "x_disable_stats": True},
        )
        log_run(run, record, curve)
        run.finish()
    print(json.dumps({"config": run_args.config(), "stored": stored is not None, "record": record}))
