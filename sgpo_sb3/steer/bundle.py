"""The SteerGenPO bundle: one zip of JSON, safetensors and npz members, in formats that cannot run code.

Members: ``sgpo_bundle.json`` (format, version, latent bound and rule, each policy's record, the normalisers
present), ``base_policy.safetensors``, ``latent_policy.safetensors`` and ``<base|latent>_normalization.npz``. A policy
is recorded as ``{"class", "observation_space", "action_space", "kwargs"}`` (its constructor arguments; classes by
name from a fixed list) plus its ``state_dict`` as safetensors. Loading rebuilds the policy from the record and
loads the tensors, checked for shape, dtype and finiteness: nothing is unpickled (version-1 bundles, pickled
policies, only with ``allow_pickle``).
"""

import io
import itertools
import json
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from safetensors import SafetensorError
from safetensors.torch import load as load_tensors
from safetensors.torch import save as save_tensors
from stable_baselines3.common.policies import ActorCriticPolicy, MultiInputActorCriticPolicy
from stable_baselines3.common.torch_layers import CombinedExtractor, FlattenExtractor
from torch import nn

from sgpo_sb3.common.files import atomic_path
from sgpo_sb3.common.flow.policies import GenPOPolicy, MultiInputGenPOPolicy
from sgpo_sb3.common.normalization import Normalizer, ObservationNormalizer
from sgpo_sb3.steer.frozen_genpo import zip_path

BUNDLE_FORMAT = "sgpo-steergenpo-bundle"
BUNDLE_VERSION = 3  # 3: the rule under "latent_rule"; 2: JSON + safetensors + npz, the rule under "latent_mode";
# 1: pickled policies (read with allow_pickle=True)
RULE_KEY = {1: "latent_mode", 2: "latent_mode", 3: "latent_rule"}  # each version's JSON key of the latent rule

POLICY_CLASSES = {
    "GenPOPolicy": GenPOPolicy,
    "MultiInputGenPOPolicy": MultiInputGenPOPolicy,
    "ActorCriticPolicy": ActorCriticPolicy,
    "MultiInputActorCriticPolicy": MultiInputActorCriticPolicy,
}
FEATURE_EXTRACTORS = {"FlattenExtractor": FlattenExtractor, "CombinedExtractor": CombinedExtractor}
CLASS_ARGUMENTS: dict[
    str, tuple[str, Callable[[str], Any]]
] = {  # constructor argument -> (what it is, how a name is resolved)
    "activation_fn": ("a torch.nn activation", lambda name: getattr(nn, name, None)),
    "optimizer_class": ("a torch.optim optimizer", lambda name: getattr(th.optim, name, None)),
    "features_extractor_class": ("an SB3 features extractor", FEATURE_EXTRACTORS.get),
}
DROPPED = {"lr_schedule"}  # training-only; a constant stands in (the bundle is for inference)


class BundleFormatError(ValueError):
    """A bundle member that does not hold what the format says; the message names it."""


def space_to_json(space: spaces.Space, what: str) -> dict[str, Any]:
    """A Box as {shape, dtype, low, high}; a Dict of Boxes as {"dict": {key: Box record}} (keys in order)."""
    if isinstance(space, spaces.Dict):
        return {"dict": {key: space_to_json(entry, f"{what}[{key!r}]") for key, entry in space.spaces.items()}}
    if not isinstance(space, spaces.Box):
        raise ValueError(f"the bundle stores Box spaces and Dicts of them only; the {what} space is {space}")
    return {"shape": list(space.shape), "dtype": str(space.dtype), "low": space.low.tolist(), "high": space.high.tolist()}


def space_from_json(record: Any, what: str) -> spaces.Box | spaces.Dict:
    if isinstance(record, dict) and "dict" in record:
        if not isinstance(record["dict"], dict):
            raise BundleFormatError(f"the {what} space record's dict is not a JSON object")
        return spaces.Dict({key: space_from_json(entry, f"{what}[{key!r}]") for key, entry in record["dict"].items()})
    try:
        return spaces.Box(
            np.array(record["low"], dtype=record["dtype"]),
            np.array(record["high"], dtype=record["dtype"]),
            dtype=record["dtype"],
        )
    except (KeyError, TypeError, ValueError) as error:
        raise BundleFormatError(f"the {what} space record is not a Box ({error})") from None


def policy_record(policy: ActorCriticPolicy) -> tuple[dict[str, Any], bytes]:
    """(JSON record, safetensors bytes) of a GenPOPolicy or SB3 ActorCriticPolicy."""
    name = next((key for key, cls in POLICY_CLASSES.items() if type(policy) is cls), None)
    if name is None:
        raise ValueError(
            f"the bundle stores GenPO's and SB3's Mlp and MultiInput policies ({sorted(POLICY_CLASSES)}), not "
            f"{type(policy).__name__}"
        )
    kwargs = {}
    for key, value in policy._get_constructor_parameters().items():
        if key in DROPPED or key in ("observation_space", "action_space"):
            continue
        if key in CLASS_ARGUMENTS:
            if value is not None and CLASS_ARGUMENTS[key][1](value.__name__) is not value:
                raise ValueError(f"the bundle stores {key} as {CLASS_ARGUMENTS[key][0]} by name; {value} is not one")
            value = None if value is None else value.__name__
        kwargs[key] = value
    try:
        json.dumps(kwargs)
    except TypeError as error:
        raise ValueError(f"a constructor argument of {name} has no JSON form: {error}") from None
    record = {
        "class": name,
        "observation_space": space_to_json(policy.observation_space, "observation"),
        "action_space": space_to_json(policy.action_space, "action"),
        "kwargs": kwargs,
    }
    state = {key: tensor.detach().cpu().contiguous() for key, tensor in policy.state_dict().items()}
    return record, save_tensors(state)


def policy_from_record(record: Any, tensors: bytes, device: th.device, member: str) -> ActorCriticPolicy:
    """Rebuild a policy from its record and load its tensors (strict: every parameter present, none extra)."""
    if not isinstance(record, dict) or not {"class", "observation_space", "action_space", "kwargs"} <= set(record):
        raise BundleFormatError(f"the record of {member} lacks class, observation_space, action_space or kwargs")
    policy_class = POLICY_CLASSES.get(record["class"])
    if policy_class is None:
        raise BundleFormatError(f"{member}: unknown policy class {record['class']!r}; known: {sorted(POLICY_CLASSES)}")
    kwargs = dict(record["kwargs"]) if isinstance(record["kwargs"], dict) else None
    if kwargs is None:
        raise BundleFormatError(f"{member}: kwargs must be a JSON object")
    for key, (what, resolve) in CLASS_ARGUMENTS.items():
        if kwargs.get(key) is not None:
            resolved = resolve(kwargs[key]) if isinstance(kwargs[key], str) else None
            if resolved is None:
                raise BundleFormatError(f"{member}: {key} {kwargs[key]!r} is not {what} this sgpo knows")
            kwargs[key] = resolved
    observation_space = space_from_json(record["observation_space"], f"{member} observation")
    action_space = space_from_json(record["action_space"], f"{member} action")
    check_policy_size(kwargs, len(tensors), member)
    try:
        policy = policy_class(observation_space, action_space, lambda _: 0.0, **kwargs)
        state = load_tensors(tensors)
        check_tensors(state, policy.state_dict(), member)
        policy.load_state_dict(state, strict=True)
    except (
        TypeError,
        ValueError,
        RuntimeError,
        SafetensorError,
    ) as error:  # wrong kwargs, not safetensors, missing or extra tensors
        raise BundleFormatError(f"{member} does not rebuild: {error}") from None
    return policy.to(device)


MAX_LAYER_WIDTH = 65_536  # units of one hidden layer a bundle may declare
MAX_FLOW_STEPS = 10_000


def check_policy_size(kwargs: dict[str, Any], tensor_bytes: int, member: str) -> None:
    """Refuse, before anything is allocated, kwargs that declare layers wider than MAX_LAYER_WIDTH, more than
    MAX_FLOW_STEPS flow steps, or a network whose hidden layers alone (a lower bound of its parameters, at 2 bytes each)
    need more bytes than the tensors stored: such a policy could not load them, and building it first could take
    gigabytes."""
    archs: list[Any] = []
    net_arch = kwargs.get("net_arch")
    archs += list(net_arch.values()) if isinstance(net_arch, dict) else [net_arch] if net_arch is not None else []
    archs += [kwargs["time_net_arch"]] if kwargs.get("time_net_arch") is not None else []
    hidden = 0
    for arch in archs:
        if not isinstance(arch, list) or not all(
            isinstance(width, int) and not isinstance(width, bool) and 1 <= width <= MAX_LAYER_WIDTH for width in arch
        ):
            raise BundleFormatError(f"{member}: layer widths must be integers in [1, {MAX_LAYER_WIDTH}], got {arch!r}")
        hidden += sum(a * b for a, b in itertools.pairwise(arch))
    for key, bound in (("flow_steps", MAX_FLOW_STEPS), ("time_embed_dim", MAX_LAYER_WIDTH)):
        value = kwargs.get(key)
        if value is not None and not (isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= bound):
            raise BundleFormatError(f"{member}: {key} must be an integer in [1, {bound}], got {value!r}")
    if 2 * hidden > tensor_bytes:
        raise BundleFormatError(
            f"{member}: its kwargs declare at least {hidden:,} parameters, more than its {tensor_bytes:,} bytes of tensors "
            "hold"
        )


def check_tensors(state: dict[str, th.Tensor], expected: dict[str, th.Tensor], member: str) -> None:
    """Every tensor of the rebuilt policy present, of its shape and dtype, and finite; none extra (a BundleFormatError
    names the first that is not: NaN weights would make every action NaN)."""
    missing, extra = sorted(set(expected) - set(state)), sorted(set(state) - set(expected))
    if missing or extra:
        raise BundleFormatError(f"{member}: tensors missing {missing[:5]} / not of this policy {extra[:5]}")
    for name, tensor in state.items():
        reference = expected[name]
        if tensor.shape != reference.shape or tensor.dtype != reference.dtype:
            raise BundleFormatError(
                f"{member}: tensor {name} is {tensor.dtype}{tuple(tensor.shape)}, the policy's is "
                f"{reference.dtype}{tuple(reference.shape)}"
            )
        if tensor.is_floating_point() and not bool(th.isfinite(tensor).all()):
            raise BundleFormatError(f"{member}: tensor {name} holds NaN or inf")


def write_bundle(
    path: str | Path,
    base: GenPOPolicy,
    latent: ActorCriticPolicy,
    normalizers: dict[str, Any],
    latent_bound: float,
    latent_rule: str,
) -> Path:
    """Write both policies, the normalisers present ({"base": ..., "latent": ...}, None if absent) and the settings to
    one zip (``.zip`` added if missing), all at once; never over a directory."""
    path = Path(path)
    if path.suffix != ".zip":
        path = path.with_suffix(".zip")
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a directory; give the bundle a file name")
    base_record, base_tensors = policy_record(base)
    latent_record, latent_tensors = policy_record(latent)
    settings = {
        "format": BUNDLE_FORMAT,
        "version": BUNDLE_VERSION,
        "latent_bound": latent_bound,
        RULE_KEY[BUNDLE_VERSION]: latent_rule,
        "base_policy": base_record,
        "latent_policy": latent_record,
        "normalizers": sorted(name for name, normalizer in normalizers.items() if normalizer is not None),
    }
    members = {
        "sgpo_bundle.json": json.dumps(settings).encode(),
        "base_policy.safetensors": base_tensors,
        "latent_policy.safetensors": latent_tensors,
    }
    for name, normalizer in normalizers.items():
        if normalizer is not None:
            buffer = io.BytesIO()
            np.savez(buffer, **normalizer.to_arrays())
            members[f"{name}_normalization.npz"] = buffer.getvalue()
    with atomic_path(path) as temporary, zipfile.ZipFile(temporary, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return path


def read_bundle(
    path: str | Path, device: th.device, allow_pickle: bool = False
) -> tuple[GenPOPolicy, ActorCriticPolicy, dict[str, Any], dict[str, Any]]:
    """(base policy, latent policy, normalisers by name, settings) of a bundle, read without running code from it; a
    ValueError naming the problem for a missing, truncated, foreign, oversized or inconsistent file."""
    path = zip_path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no SteerGenPO bundle at {path}")
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            check_member_sizes(archive, path)
            if "sgpo_bundle.json" not in names:
                raise ValueError(f"{path} is not a SteerGenPO bundle (no sgpo_bundle.json)")
            settings = json.loads(archive.read("sgpo_bundle.json"))
            if not isinstance(settings, dict) or settings.get("format") != BUNDLE_FORMAT:
                raise ValueError(f"{path} is not a SteerGenPO bundle (sgpo_bundle.json is not a {BUNDLE_FORMAT!r} record)")
            version = settings.get("version")
            if type(version) is not int or version not in RULE_KEY:
                raise ValueError(
                    f"{path} is a bundle of version {version!r}; this sgpo reads versions 2 and {BUNDLE_VERSION} (and 1 "
                    "with allow_pickle)"
                )
            if version == 1:
                if not allow_pickle:
                    raise ValueError(
                        f"{path} is a version-1 bundle: its policies are pickles, which can run code when loaded. If you made "
                        "it "
                        "yourself, load it with SteerGenPO.load(path, allow_pickle=True) and save() it again to get a "
                        "version-2 bundle"
                    )
                base, latent = _pickled_policies(archive, device)
                expected = {name for name in ("base", "latent") if f"{name}_normalization.npz" in names}
            else:
                missing = sorted(
                    {"latent_bound", RULE_KEY[version], "base_policy", "latent_policy", "normalizers"} - set(settings)
                )
                if missing:
                    raise ValueError(f"{path}: sgpo_bundle.json lacks {missing}")
                base = policy_from_record(
                    settings["base_policy"], archive.read("base_policy.safetensors"), device, "base_policy"
                )
                latent = policy_from_record(
                    settings["latent_policy"], archive.read("latent_policy.safetensors"), device, "latent_policy"
                )
                expected = settings["normalizers"]
                if (
                    not isinstance(expected, list)
                    or not set(expected) <= {"base", "latent"}
                    or len(set(expected)) != len(expected)
                ):
                    raise ValueError(
                        f"{path}: sgpo_bundle.json's normalizers must list 'base' and/or 'latent', got {expected!r}"
                    )
                expected = set(expected)
                unnamed = sorted(
                    name for name in ("base", "latent") if f"{name}_normalization.npz" in names and name not in expected
                )
                if unnamed:  # a member the record does not name would be dropped silently
                    raise ValueError(
                        f"{path}: it holds {unnamed} normaliser member(s) that sgpo_bundle.json's normalizers does not list"
                    )
            absent = sorted(name for name in expected if f"{name}_normalization.npz" not in names)
            if absent:
                raise ValueError(f"{path}: the {absent} normaliser member(s) it names are missing")
            normalizers = {name: _read_normalizer(archive, f"{name}_normalization.npz") for name in expected}
    except BundleFormatError as error:
        raise ValueError(f"{path}: {error}") from None
    except (zipfile.BadZipFile, EOFError, KeyError, json.JSONDecodeError, UnicodeDecodeError, RuntimeError, OSError) as error:
        raise ValueError(f"{path} is not a readable SteerGenPO bundle (truncated or corrupt): {error}") from error
    settings["latent_rule"] = settings.pop(RULE_KEY[version], None)  # read under the name of this version
    return base, latent, normalizers, settings


MAX_MEMBER_BYTES = 1 << 30  # uncompressed size of one bundle member: larger is refused before it is read
MAX_JSON_BYTES = 16 << 20  # the JSON record


def check_member_sizes(archive: zipfile.ZipFile, path: Path) -> None:
    """Refuse a bundle whose members claim more than the bounds when uncompressed, before reading any (a zip bomb costs
    nothing then); reading stops at the claimed size, so a member cannot be larger than it says."""
    for info in archive.infolist():
        limit = MAX_JSON_BYTES if info.filename.endswith(".json") else MAX_MEMBER_BYTES
        if info.file_size > limit:
            raise ValueError(f"{path}: member {info.filename} is {info.file_size:,} bytes uncompressed (at most {limit:,})")


def _read_normalizer(archive: zipfile.ZipFile, member: str) -> Normalizer:
    """A normaliser member: an npz of plain arrays (object arrays and pickles are refused)."""
    try:
        return ObservationNormalizer.from_arrays(np.load(io.BytesIO(archive.read(member)), allow_pickle=False))
    except (ValueError, KeyError, OSError, zipfile.BadZipFile) as error:
        raise BundleFormatError(f"{member} is not an npz of normaliser statistics ({error})") from None


def _pickled_policies(archive: zipfile.ZipFile, device: th.device):
    """The version-1 members (SB3 policy.save pickles); only reached with allow_pickle=True."""
    base = GenPOPolicy.load(io.BytesIO(archive.read("base_policy.pt")), device=device)  # type: ignore[arg-type]  # th.load reads a file object
    latent = ActorCriticPolicy.load(io.BytesIO(archive.read("latent_policy.pt")), device=device)  # type: ignore[arg-type]
    return base, latent
