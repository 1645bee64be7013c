"""Shipping a run folder into pretrained/ as a small, self-contained controller (``scripts/ship_run.py`` is its
command line).

What is copied: the final model (an unfinished run's newest complete checkpoint, with the statistics saved beside it:
a training longer than one machine's session continues from it with ``sgpo train ... -i MODEL.zip``; or the checkpoint
named, a ppo or genpo run's), its config / args / command, the VecNormalize statistics (npz and SB3's pkl), the
monitor files and the tracking results that measured the model shipped (each names the file it measured); not the
checkpoints or TensorBoard logs. The model is saved again without its optimizer's moments (a fresh optimizer state:
the policy and everything predict uses are as trained; training resumed from it restarts Adam's averages), which
halves its size. A steer run's frozen base is recorded relative to the shipped folder with the shipped base's SHA-256,
so the base must be shipped first: the folder ``base`` names (default: the one under the same pretrained/ root named
as the base's run folder), refused unless its policy parameters and statistics are the trained-on base's. No path of
the training machine is kept: ``config.yml`` and ``args.yml`` name files relative to the shipped folder (the config
file as ``zoo_configs/<algo>.yml``), and ``command.txt`` is the ``sgpo`` command line without the interpreter.
Nothing in the destination is overwritten.
"""

import io
import json
import os
import re
import shutil
import zipfile
from pathlib import Path

KEPT = (
    "*.monitor.csv",
    "latent_rules*.json",
    "latent_rules*.csv",
    "validation.json",  # a steer run: what its validation found (on return)
    "validation_paths.json",  # or on the reference paths (--validate-on paths)
    "steergenpo.zip",  # a steer run: the controller it deployed (a bundle, loaded without code)
)
TRACKING = ("command_tracking*.json", "command_grid*.json")  # `sgpo track`'s results, each naming the model file it measured


def ship(
    run: Path,
    destination_root: Path,
    env_id: str,
    folder_name: str | None = None,
    base: Path | None = None,
    checkpoint_steps: int | None = None,
) -> Path:
    """Ship ``run`` as ``destination_root/<folder_name>`` (default: the run folder's own name); a steer run's frozen
    base as the shipped GenPO folder ``base`` (default: the one named as the base's run folder); ``checkpoint_steps``:
    that checkpoint of a ppo or genpo run instead of its final model."""
    from rl_zoo3.utils import ALGOS

    from sgpo_sb3.zoo.configs import register_algorithms
    from sgpo_sb3.zoo.evaluation import controller_file
    from sgpo_sb3.zoo.experiment import truncate_monitor
    from sgpo_sb3.zoo.runs import CHECKPOINT_PATTERN, env_name, run_algo, run_model, run_vecnormalize

    register_algorithms()
    algo, name = run_algo(run), env_name(env_id)
    target = destination_root / (folder_name or run.name)
    if target.exists():
        raise FileExistsError(f"{target} exists; nothing is overwritten")
    if checkpoint_steps is not None and algo == "steergenpo":  # its deployed bundle and validation are the run's choice
        raise ValueError(f"{run} is a steer run: it ships as it deployed (its validation picks among its checkpoints)")
    model_path = run_model(run, env_id, checkpoint_steps)
    statistics = run_vecnormalize(run, env_id, model_path)
    target.mkdir(parents=True)
    try:
        shutil.copytree(run / name, target / name)
        # what `sgpo track` measured to be kept: a steer run's deployed bundle where it has one, else the model shipped
        measured = controller_file(run, env_id).name if algo == "steergenpo" else model_path.name
        _copy_results(run, target, measured, KEPT if checkpoint_steps is None else ("*.monitor.csv",))
        if checkpoint := CHECKPOINT_PATTERN.search(model_path.name):
            # an unfinished run ships its newest checkpoint: with the statistics saved beside it (a finished run keeps its
            # own in <ENV>/), and its monitor files cut to the episodes that ended within the checkpoint's steps
            if statistics is not None:
                for suffix in (".npz", ".pkl"):
                    if statistics.with_suffix(suffix).is_file():
                        shutil.copy2(statistics.with_suffix(suffix), target / name / f"vecnormalize{suffix}")
            monitors = sorted(target.glob("*.monitor.csv"))
            for monitor in monitors:
                truncate_monitor(monitor, int(checkpoint.group(1)) // len(monitors))
        model = ALGOS[algo].load(model_path, device="cpu")
        policy = model.policy
        learning_rate = policy.optimizer.param_groups[0]["lr"]
        policy.optimizer = policy.optimizer_class(policy.parameters(), lr=learning_rate, **policy.optimizer_kwargs)  # type: ignore[call-arg]  # SB3 types its optimizer_class as the base Optimizer
        model.save(target / f"{name}.zip")
        for recorded in ("config.yml", "args.yml"):
            if (target / name / recorded).is_file():
                _portable(target / name / recorded, destination_root.parent, target, algo, base, name)
        _portable_command(target / name / "command.txt")
    except BaseException:
        shutil.rmtree(target)  # a refused or failed ship leaves nothing half-written behind
        raise
    return target


def _copy_results(run: Path, target: Path, model: str, kept: tuple[str, ...]) -> None:
    """The run's files matching ``kept``, and its tracking results that measured ``model`` (the file shipped, or a steer
    run's bundle): those of an unfinished run's earlier checkpoints, of the final model beside a named checkpoint, or
    that do not say what they measured, stay behind."""
    for pattern in kept:
        for file in run.glob(pattern):
            shutil.copy2(file, target / file.name)
    for pattern in TRACKING:
        for file in run.glob(pattern):
            if measured_model(file) == model:
                shutil.copy2(file, target / file.name)


def measured_model(tracking: Path) -> str | None:
    """The model file a tracking result measured (``None``: it does not say, or is not a result this sgpo wrote)."""
    try:
        recorded = json.loads(tracking.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError):
        return None
    return recorded.get("model") if isinstance(recorded, dict) else None


CHECKPOINT_STATISTICS = re.compile(r"rl_model_vecnormalize_\d+_steps(\.npz|\.pkl)$")


def shipped_counterpart(folder: Path, inside: str, name: str) -> Path:
    """Where ``ship`` put a base's file in its shipped folder: an unfinished base's checkpoint and the statistics saved
    with it became the folder's ``<ENV>.zip`` and ``<ENV>/vecnormalize.*``; any other file kept its place."""
    from sgpo_sb3.zoo.runs import CHECKPOINT_PATTERN

    leaf = Path(inside).name
    if CHECKPOINT_PATTERN.fullmatch(leaf):
        return folder / f"{name}.zip"
    if statistics := CHECKPOINT_STATISTICS.fullmatch(leaf):
        return folder / name / f"vecnormalize{statistics.group(1)}"
    return folder / inside


def _portable(config: Path, pretrained_root: Path, target: Path, algo: str, base: Path | None, name: str) -> None:
    """Rewrite a run file's machine paths: the latent wrapper's base (and its statistics) to the shipped base (``base``,
    or the folder of the trained-on base's name under the same pretrained/ root), with that file's SHA-256, once its
    contents are checked to be the trained-on base's; the config file to ``zoo_configs/<algo>.yml``. ``name``: the
    env's folder name (``<ENV>``) in both runs."""
    from sgpo_sb3.common.files import file_sha256

    original = config.read_text().splitlines()
    lines: list[str | None] = list(original)  # None: a line dropped
    for index, line in enumerate(original):
        stripped = line.strip().lstrip("- ").strip()
        indent = line[: len(line) - len(line.lstrip())]
        for key in ("base:", "base_normalization:"):
            if stripped.startswith(key) and "/genpo/" in stripped:
                absolute = stripped[len(key) :].strip()
                run_folder, inside = absolute.rsplit("/genpo/", 1)[1].split("/", 1)
                shipped = shipped_counterpart(base or pretrained_root / "genpo" / run_folder, inside, name)
                if not shipped.exists():
                    raise FileNotFoundError(
                        f"the base {absolute} is not shipped as {shipped}; ship it first (or name it: --base)"
                    )
                _same_contents(Path(absolute), shipped)
                portable = line.replace(absolute, os.path.relpath(shipped, target))
                lines[index] = portable + (f"\n{indent}base_sha256: {file_sha256(shipped)}" if key == "base:" else "")
        if stripped.startswith("base_sha256:"):
            lines[index] = None  # the trained-on base's hash: replaced by the shipped base's, written beside its path
        if stripped.endswith(f"/{algo}.yml") and stripped.startswith("/"):
            lines[index] = line.replace(stripped, f"zoo_configs/{algo}.yml")
    config.write_text("\n".join(line for line in lines if line is not None) + "\n")


def _same_contents(trained_on: Path, shipped: Path) -> None:
    """Refuse a shipped base that is not the one the steer run was trained on: the model zips' policy parameters
    (``policy.pth``, read as tensors only) or the statistics' arrays must be equal."""
    import numpy as np
    import torch as th

    if not trained_on.is_file():
        raise FileNotFoundError(f"the trained-on base {trained_on} is gone: its shipped copy cannot be checked")
    if shipped.suffix == ".zip":
        with zipfile.ZipFile(trained_on) as a, zipfile.ZipFile(shipped) as b:
            ours, theirs = (th.load(io.BytesIO(z.read("policy.pth")), weights_only=True) for z in (a, b))
        same = ours.keys() == theirs.keys() and all(th.equal(ours[key], theirs[key]) for key in ours)
    else:
        with np.load(trained_on) as a, np.load(shipped) as b:
            same = set(a.files) == set(b.files) and all(np.array_equal(a[key], b[key]) for key in a.files)
    if not same:
        raise ValueError(f"{shipped} is not the base the run was trained on ({trained_on}): name its shipped copy with --base")


def _portable_command(command: Path) -> None:
    """``command.txt`` as ``sgpo <arguments>`` (or, for a module run, e.g. a study cell's worker, ``python -m <module>
    <arguments>``): without the interpreter and the install's path."""
    if not command.is_file():
        return
    words = command.read_text().split()
    start = next((i for i, word in enumerate(words) if word.endswith("/sgpo") or word == "sgpo"), None)
    if start is not None:
        command.write_text(" ".join(["sgpo", *words[start + 1 :]]) + "\n")
    elif "-m" in words[1:2]:
        command.write_text(" ".join(["python", *words[1:]]) + "\n")
