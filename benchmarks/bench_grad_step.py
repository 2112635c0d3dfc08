"""FLOPs and FLOP rate of one PEARL gradient step against a dense MLP update in the same run.

    python benchmarks/bench_grad_step.py [--steps 30] [--variant structured|paper] [--threads 1]
        [--out benchmarks/results/bench_grad_step.json]
    python benchmarks/bench_grad_step.py --ab hhrc_suite.training.color_kernels.LOOPS [--rounds 10]

``--ab MODULE.FLAG``: instead, an A/B of one boolean switch of the training code in one process: one trainer,
``--rounds`` rounds of 5 gradient steps with the flag True and 5 with it False (the order alternating by round);
prints the median over rounds of new/old thread CPU time per step (new = True) and the load average.

FLOPs are counted with `torch.utils.flop_counter.FlopCounterMode` (forward and backward of one
step of the experiment's default config: meta-batch 8 x 128 transitions, context 8 x 64). The rate
is FLOPs / median seconds per step. The reference: an MLP (obs_dim -> 256 -> 256 -> n_actions)
trained with Adam on 1,024 rows, the same thread count, timed in the same process, alternating with
the PEARL steps so that both see the same load. ratio = PEARL rate / reference rate (issue 13: >= 0.6).

The count is of matmuls only (what FlopCounterMode sees); the color layers' elementwise passes, in torch ops
or in `training/color_kernels.py`'s C loops (``color_kernels`` in the result says which ran), add none.
Under the counter the color layers' chunk loops run in Python; in the timed steps they run whole in C
(``color_loops``), with the same matmuls through torch's sgemm_ (tests/test_networks.py checks that the C loops'
own count, ``color_kernels.gemm_flops``, equals the counter's for the Python loop, and that the bits agree).
The slot attention runs as torch ops under the counter and in C in the timed steps (``slot_kernel``,
`training/slot_kernels.py`), with the same products.

On a shared box the wall-clock ratio also measures how often the longer step is preempted, so the
same ratio from the thread's CPU time (``time.thread_time``) is reported beside it (``ratio_cpu``),
with the load average at the start.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from hhrc_suite.training import color_kernels, slot_kernels
from hhrc_suite.training.experiment import VARIANTS, ExperimentConfig, machine_description, sample_tasks
from hhrc_suite.training.loop import seeded_trainer


def flops(fn) -> int:
    with FlopCounterMode(display=False) as counter:
        fn()
    return int(counter.get_total_flops())


def dense_reference(obs_dim: int, n_actions: int, rows: int = 1024):
    net = torch.nn.Sequential(torch.nn.Linear(obs_dim, 256), torch.nn.ReLU(), torch.nn.Linear(256, 256),
                              torch.nn.ReLU(), torch.nn.Linear(256, n_actions))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    x, y = torch.randn(rows, obs_dim), torch.randn(rows, n_actions)

    def step():
        loss = ((net(x) - y) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return step


def ab_switch(trainer, name: str, rounds: int, steps: int = 5) -> dict:
    """New/old thread CPU time per gradient step of one trainer, the boolean ``name`` (module.attribute) on/off."""
    import importlib

    module_name, attr = name.rsplit(".", 1)
    module = importlib.import_module(module_name)
    original = getattr(module, attr)
    for _ in range(3):
        trainer.gradient_step()
    load, per_step, ratios = os.getloadavg()[0], {True: [], False: []}, []
    try:
        for r in range(rounds):
            for value in ((True, False) if r % 2 == 0 else (False, True)):
                setattr(module, attr, value)
                c0 = time.thread_time()
                for _ in range(steps):
                    trainer.gradient_step()
                per_step[value].append((time.thread_time() - c0) / steps)
            ratios.append(per_step[True][-1] / per_step[False][-1])
    finally:
        setattr(module, attr, original)
    result = {"switch": name, "rounds": rounds, "steps_per_block": steps, "load_average_1min": load,
              "load_average_1min_end": os.getloadavg()[0], "new_over_old_cpu_median": float(np.median(ratios)),
              "new_over_old_cpu_min": float(min(ratios)), "new_over_old_cpu_max": float(max(ratios)),
              "new_cpu_seconds_per_step": float(np.median(per_step[True])),
              "old_cpu_seconds_per_step": float(np.median(per_step[False]))}
    print(result)
    return result


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--variant", default="structured", choices=sorted(VARIANTS))
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", default="benchmarks/results/bench_grad_step.json")
    parser.add_argument("--ab", metavar="MODULE.FLAG", help="A/B of a boolean switch (see above) instead")
    parser.add_argument("--rounds", type=int, default=10)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    cfg = ExperimentConfig(n_train_tasks=16, n_eval_train_tasks=16).with_overrides([f"pearl.variant={args.variant}"])
    pcfg = dataclasses.replace(cfg.pearl, num_grad_steps_per_iteration=1, torch_num_threads=args.threads)
    trainer = seeded_trainer(pcfg, sample_tasks(cfg)["train"])
    trainer.train_iteration()  # fills the buffers
    if args.ab:
        return ab_switch(trainer, args.ab, args.rounds)
    obs_dim, n_actions = trainer.obs_dim, trainer.n_actions
    ref = dense_reference(obs_dim, n_actions)
    pearl_step = trainer.gradient_step
    f_pearl, f_ref = flops(pearl_step), flops(ref)
    for _ in range(3):
        pearl_step(), ref()
    wall = {"pearl": [], "ref": []}
    cpu = {"pearl": [], "ref": []}
    load = os.getloadavg()[0]
    for _ in range(args.steps):  # alternate so that both see the same load
        for name, fn in (("pearl", pearl_step), ("ref", ref)):
            w0, c0 = time.perf_counter(), time.thread_time()
            fn()
            wall[name].append(time.perf_counter() - w0)
            cpu[name].append(time.thread_time() - c0)
    sp, sr = float(np.median(wall["pearl"])), float(np.median(wall["ref"]))
    cp, cr = float(np.median(cpu["pearl"])), float(np.median(cpu["ref"]))
    result = {
        "variant": args.variant, "threads": args.threads, "steps": args.steps, "machine": machine_description(),
        "load_average_1min": load, "color_kernels": color_kernels.available(),
        "color_loops": color_kernels.loops_usable(),
        "slot_kernel": slot_kernels.ENABLED and slot_kernels.available(),
        "pearl_flops_per_step": f_pearl, "pearl_seconds_per_step": sp, "pearl_gflops": f_pearl / sp / 1e9,
        "reference_flops_per_step": f_ref, "reference_seconds_per_step": sr, "reference_gflops": f_ref / sr / 1e9,
        "pearl_cpu_seconds_per_step": cp, "reference_cpu_seconds_per_step": cr,
    }
    result["ratio"] = result["pearl_gflops"] / result["reference_gflops"]
    result["ratio_cpu"] = (f_pearl / cp) / (f_ref / cr)
    report(result, args.out)
    return result


if __name__ == "__main__":
    main()
