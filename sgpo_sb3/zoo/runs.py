"""Where things live in an rl-zoo3 run folder (``<log>/<algo>/<ENV>_<id>/``)."""

import contextlib
import fcntl
import json
import os
import pickletools
import re
import warnings
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml
from huggingface_sb3 import EnvironmentName

from sgpo_sb3.common.files import atomic_write, file_sha256
from sgpo_sb3.zoo.literals import NoAliases

if TYPE_CHECKING:
    from collections.abc import Callable

    import gymnasium as gym

CHECKPOINT_PATTERN = re.compile(r"rl_model_(\d+)_steps\.zip$")


def env_name(env_id: str) -> str:
    """rl-zoo3's folder-safe name of an env id (``sgpo_envs/Task-v0`` -> ``sgpo_envs-Task-v0``)."""
    return str(EnvironmentName(env_id))


def saved_timesteps(model_path: Path) -> int:
    """``num_timesteps`` of an SB3 zip, read from its JSON ``data`` member (no unpickling, no model built)."""
    with zipfile.ZipFile(model_path) as archive:
        return int(json.loads(archive.read("data"))["num_timesteps"])


def checkpoints(run_dir: Path) -> list[tuple[int, Path]]:
    """Every ``rl_model_<N>_steps.zip`` in a run folder as (N, path), newest first."""
    found = [
        (int(m.group(1)), p) for p in Path(run_dir).glob("rl_model_*_steps.zip") if (m := CHECKPOINT_PATTERN.search(p.name))
    ]
    return sorted(found, reverse=True)


def latest_complete_checkpoint(run_dir: Path) -> tuple[Path, int] | None:
    """The newest checkpoint written to the end, and its step count, or None: what a killed run resumes from and
    what an unfinished run is evaluated with. Nothing is unpickled to decide it.

    A checkpoint with a manifest (``rl_model_<N>_steps.manifest.json``, written last by sgpo's checkpoints) is
    complete when every file it lists has its recorded size and SHA-256. Without one (a run killed before the
    manifest, or checkpoints of older runs), the model zip must open, pass its CRC checks and hold SB3's ``data``
    member, and the statistics (required when the run saved any) must parse as a pickle to its STOP opcode
    (read with pickletools, which executes nothing). Incomplete checkpoints are skipped with a warning.
    """
    run_dir = Path(run_dir)
    for steps, path in checkpoints(run_dir):
        if checkpoint_complete(run_dir, steps):
            return path, steps
        warnings.warn(
            f"skipping checkpoint {path.name} of {run_dir}: written only in part (the run was killed while saving it)",
            stacklevel=2,
        )
    return None


def checkpoint_complete(run_dir: Path, steps: int) -> bool:
    """Whether the checkpoint of ``steps`` steps was written to the end (``latest_complete_checkpoint``'s test)."""
    run_dir = Path(run_dir)
    manifest = checkpoint_manifest(run_dir, steps)
    if manifest.is_file():
        return _manifest_matches(manifest)
    with_statistics = any(run_dir.glob("rl_model_vecnormalize_*_steps.pkl"))
    path = run_dir / f"rl_model_{steps}_steps.zip"
    return _complete_zip(path) and (not with_statistics or _complete_pickle(checkpoint_vecnormalize(run_dir, steps)))


def checkpoint_manifest(run_dir: Path, steps: int) -> Path:
    return Path(run_dir) / f"rl_model_{steps}_steps.manifest.json"


def file_digest(path: Path) -> dict[str, Any]:
    """A checkpoint manifest's record of a file: its size and SHA-256."""
    return {"size": path.stat().st_size, "sha256": file_sha256(path)}


def write_manifest(
    manifest: Path, files: list[Path], wall_s: float | None = None, curriculum: list[Any] | None = None
) -> None:
    """Size and SHA-256 of each file, written to a temporary name and renamed (the checkpoint's last write), the
    run's training wall time up to the checkpoint (seconds, before any resume included) and each training env's
    curriculum state (``curriculum_state()``, JSON data) where given."""
    record: dict[str, Any] = {"files": {file.name: file_digest(file) for file in files}}
    if wall_s is not None:
        record["wall_s"] = round(wall_s, 2)
    if curriculum is not None:
        record["curriculum"] = curriculum
    atomic_write(manifest, json.dumps(record, indent=1) + "\n")


def _manifest_entry(run_dir: Path, steps: int, key: str) -> Any:
    """One entry of the checkpoint's manifest, or None (no manifest, an unreadable one, or no such entry)."""
    try:
        return json.loads(checkpoint_manifest(run_dir, steps).read_text()).get(key)
    except (OSError, ValueError, AttributeError):
        return None


def checkpoint_wall_s(run_dir: Path, steps: int) -> float | None:
    """The training wall time its manifest records for the checkpoint of ``steps`` steps, or None (no manifest, or
    one written before manifests recorded it)."""
    value = _manifest_entry(run_dir, steps, "wall_s")
    return float(value) if isinstance(value, (int, float)) else None


def checkpoint_curriculum(run_dir: Path, steps: int) -> list[Any] | None:
    """The training envs' curriculum states its manifest records for the checkpoint of ``steps`` steps, or None."""
    value = _manifest_entry(run_dir, steps, "curriculum")
    return value if isinstance(value, list) else None


def _manifest_matches(manifest: Path) -> bool:
    try:
        files = json.loads(manifest.read_text())["files"]
        return all(
            (manifest.parent / name).is_file() and file_digest(manifest.parent / name) == record
            for name, record in files.items()
        )
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False


def _complete_zip(path: Path) -> bool:
    try:
        with zipfile.ZipFile(path) as archive:
            # a truncated SB3 zip can expose the end record of the torch zip nested in it: require SB3's own member
            return "data" in archive.namelist() and archive.testzip() is None
    except (zipfile.BadZipFile, OSError, EOFError):
        return False


def _complete_pickle(path: Path) -> bool:
    """The file parses as one pickle up to its STOP opcode (pickletools reads opcodes; it runs nothing)."""
    try:
        with open(path, "rb") as file:
            for opcode, _, _ in pickletools.genops(file):
                if opcode.name == "STOP":
                    return True
        return False
    except Exception:  # a corrupt stream can raise almost anything while parsing; here it only means "not usable"
        return False


def checkpoint_vecnormalize(run_dir: Path, steps: int) -> Path:
    """The VecNormalize statistics saved with the checkpoint of ``steps`` steps."""
    return run_dir / f"rl_model_vecnormalize_{steps}_steps.pkl"


def check_run_env(run_dir: Path, env_id: str) -> None:
    """Refuse a run folder whose ``args.yml`` records another env than ``env_id`` (a run without one passes)."""
    recorded = recorded_run(run_dir)[0].get("env")
    if isinstance(recorded, str) and env_name(recorded) != env_name(env_id):
        raise ValueError(f"{run_dir} is a run of {recorded}, not of --env {env_id}")


def run_model(run_dir: Path, env_id: str, checkpoint_steps: int | None = None) -> Path:
    """The model of a finished run (``<ENV>.zip``), else its newest complete checkpoint, or with ``checkpoint_steps``
    the checkpoint of that many env steps; a clear error if there is none (a named checkpoint the run lacks, naming
    those it has, or one written only in part), or if the run was made for another env."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"run folder {run_dir} does not exist")
    check_run_env(run_dir, env_id)
    if checkpoint_steps is not None:
        saved = dict(checkpoints(run_dir))
        if checkpoint_steps not in saved:
            raise FileNotFoundError(f"{run_dir} has no checkpoint at {checkpoint_steps} steps (it has {sorted(saved)})")
        if not checkpoint_complete(run_dir, checkpoint_steps):
            raise ValueError(f"{saved[checkpoint_steps]} was written only in part (the run was killed while saving it)")
        return saved[checkpoint_steps]
    final = run_dir / f"{env_name(env_id)}.zip"
    if final.is_file():
        return final
    checkpoint = latest_complete_checkpoint(run_dir)
    if checkpoint is None:
        raise FileNotFoundError(
            f"run folder {run_dir} holds no model ({final.name} or a complete rl_model_*_steps.zip) for {env_id}"
        )
    return checkpoint[0]


def run_vecnormalize(run_dir: Path, env_id: str, model_path: Path) -> Path | None:
    """The VecNormalize statistics that belong to ``model_path`` in the run: the ``.npz`` sgpo writes (read without
    pickle), else SB3's ``.pkl`` (runs from before sgpo wrote npz), or None if the run has none."""
    match = CHECKPOINT_PATTERN.search(model_path.name)
    pickled = (
        checkpoint_vecnormalize(run_dir, int(match.group(1)))
        if match
        else Path(run_dir) / env_name(env_id) / "vecnormalize.pkl"
    )
    for candidate in (pickled.with_suffix(".npz"), pickled):
        if candidate.is_file():
            return candidate
    return None


class RunConfigLoader(NoAliases, yaml.SafeLoader):
    """yaml.safe_load plus the one Python tag rl-zoo3 writes into a run's config.yml (an OrderedDict, read as a
    dict); any other Python tag is refused, so reading a run folder runs no code; aliases are refused."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict:
    """rl-zoo3's ``!!python/object/apply:collections.OrderedDict [[[key, value], ...]]`` as a dict; any other shape under
    the tag is refused."""
    if not (isinstance(node, yaml.SequenceNode) and len(node.value) == 1 and isinstance(node.value[0], yaml.SequenceNode)):
        raise yaml.constructor.ConstructorError(
            None, None, "an OrderedDict tag must hold one list of [key, value] pairs", node.start_mark
        )
    pairs = loader.construct_sequence(node.value[0], deep=True)
    if not all(isinstance(pair, list) and len(pair) == 2 for pair in pairs):
        raise yaml.constructor.ConstructorError(None, None, "an OrderedDict tag must hold [key, value] pairs", node.start_mark)
    return dict(pairs)


RunConfigLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)


def read_run_config(config_file: Path) -> dict[str, Any]:
    """A run's ``config.yml`` as a dict, read without executing anything (clear error otherwise)."""
    try:
        with Path(config_file).open() as file:
            config = yaml.load(file, Loader=RunConfigLoader)
    except yaml.YAMLError as error:
        raise ValueError(f"{config_file} is not a config this sgpo reads safely: {error}") from None
    if not isinstance(config, dict):
        raise ValueError(f"{config_file} does not hold a mapping of hyper-parameters")
    return config


def recorded_run(run_dir: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``args.yml`` (the command's flags) and ``config.yml`` (the hyper-parameters, ``-params`` applied) a run
    was started with, read without running anything; {} for a file the run lacks."""

    def read(name: str) -> dict[str, Any]:
        found = sorted(Path(run_dir).glob(f"*/{name}"))
        return read_run_config(found[0]) if found else {}

    return read("args.yml"), read("config.yml")


def recorded_env_kwargs(run_dir: Path) -> dict[str, Any]:
    """The ``--env-kwargs`` a run was started with ({} without): the task as the run trained on it."""
    return recorded_run(run_dir)[0].get("env_kwargs") or {}


def recorded_env_wrapper(run_dir: Path) -> "Callable[[gym.Env], gym.Env] | None":
    """The ``env_wrapper`` a run was trained with (rl-zoo3's forms), its names checked before anything is imported
    (:mod:`sgpo_sb3.zoo.names`); None for a run without one."""
    wrapper = recorded_run(run_dir)[1].get("env_wrapper")
    if not wrapper:
        return None
    from rl_zoo3.utils import get_wrapper_class

    from sgpo_sb3.zoo.names import check_names

    check_names({"env_wrapper": wrapper}, f"{run_dir}: config.yml")
    return get_wrapper_class({"env_wrapper": wrapper})


def run_algo(run_dir: Path) -> str:
    """The algorithm of a run folder: what its ``args.yml`` records, else the folder it lies in (rl-zoo3's
    ``<log>/<algo>/<ENV>_<id>``), so a run folder moved elsewhere is still recognised."""
    algo = recorded_run(run_dir)[0].get("algo")
    return algo if isinstance(algo, str) else Path(run_dir).parent.name


def latest_run(log_folder: Path, algo: str, env_id: str) -> Path | None:
    """The run folder with the highest id for (algo, env), or None."""
    pattern = re.compile(rf"^{re.escape(env_name(env_id))}_(\d+)$")
    runs = [(int(m.group(1)), p) for p in (Path(log_folder) / algo).glob("*") if (m := pattern.match(p.name)) and p.is_dir()]
    return max(runs)[1] if runs else None


class RunInUse(ValueError):
    """Another process holds a run folder's lock."""


@contextlib.contextmanager
def run_lock(folder: Path, lock_name: str | None = None, holder: str = "another process"):
    """Hold an exclusive lock on ``folder`` while a process trains (or evaluates) in it: a second one refuses to start
    instead of writing the same files (a ``RunInUse`` naming ``holder``). The lock is the kernel's (flock): it ends with
    the process that holds it, however that process ends. It is taken on the folder itself (nothing is written), or on
    ``lock_name`` inside it, which then records the holder's pid."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    target = folder if lock_name is None else folder / lock_name
    descriptor = os.open(target, os.O_RDONLY if lock_name is None else os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            held = f" (it holds {target})" if lock_name is not None else ""
            raise RunInUse(f"{folder} is in use by {holder}{held}; nothing was changed") from None
        if lock_name is not None:
            os.ftruncate(descriptor, 0)
            os.write(descriptor, f"{os.getpid()}\n".encode())
        yield
    finally:
        os.close(descriptor)
