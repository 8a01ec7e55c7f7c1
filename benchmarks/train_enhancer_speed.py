"""CPU seconds per training step of each trainable baseline at its recipe's crop size.

    python benchmarks/train_enhancer_speed.py [--batch 1] [--steps 3] [--threads 1] [--names sci ruas]

One step = ``training_loss`` + backward + the recipe's optimiser step(s) through
``EnhancerModule``'s own optimiser construction, on random inputs (every key the method's
``training_inputs`` ask for) of ``--batch`` crops at the recipe's ``crop_size`` (256 where the
recipe has none: SCI trains on whole images). The first step (allocation) is not timed; the
median of ``--steps`` is printed with the recipe's batch size, so ``seconds * recipe batch /
--batch`` estimates a published-batch step.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from tae.enhancers import ENHANCERS, discover, load_enhancer
from tae.training import EnhancerModule
from tae.training.recipe import recipe_settings

DEFAULT_CROP = 256


def random_batch(inputs: tuple[str, ...], batch: int, size: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    out = {m: torch.rand(batch, 3, size, size, generator=g) * (0.2 if m in ("low", "low2") else 1.0) for m in inputs if m != "box"}
    if "box" in inputs:
        out["box"] = torch.tensor([[size / 4, size / 4, size / 2, size / 2]]).repeat(batch, 1)
    return out


def step_seconds(name: str, batch: int, steps: int) -> tuple[float, int, int]:
    enhancer = load_enhancer(name).train()
    settings = recipe_settings(enhancer)
    crop = settings.get("data", {}).get("crop_size", DEFAULT_CROP)
    optimisers = EnhancerModule(enhancer, settings.get("optim")).configure_optimizers()
    optimisers = optimisers[0] if isinstance(optimisers, tuple) else [optimisers]
    data = random_batch(tuple(enhancer.training_inputs), batch, crop)
    times = []
    for i in range(steps + 1):
        start = time.perf_counter()
        for opt in optimisers:
            opt.zero_grad()
        enhancer.training_loss(data)["loss"].backward()
        for opt in optimisers:
            opt.step()
        if i:
            times.append(time.perf_counter() - start)
    return statistics.median(times), crop, int(enhancer.training_recipe.get("batch_size", 1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1)
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--names", nargs="*", default=None)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    discover()
    names = args.names or sorted(n for n, cls in ENHANCERS.items() if cls.trainable and n != "tae")
    print(f"{'enhancer':<14}{'crop':>6}{'batch':>7}{'s/step':>10}{'recipe batch':>14}{'est. s/recipe step':>20}")
    for name in names:
        seconds, crop, recipe_batch = step_seconds(name, args.batch, args.steps)
        print(f"{name:<14}{crop:>6}{args.batch:>7}{seconds:>10.3f}{recipe_batch:>14}{seconds * recipe_batch / args.batch:>20.2f}")


if __name__ == "__main__":
    main()
