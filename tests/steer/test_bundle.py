"""The SteerGenPO bundle: its round trip, the versions it reads, and every way a file from a stranger is refused without
running code from it."""

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch as th
from conftest import make_genpo, payload
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

from sgpo_envs import LatentSteerVecEnv
from sgpo_sb3 import SteerGenPO


def test_bundle_round_trip_is_bit_identical(controller_parts, tmp_path):
    model, base_statistics, latent, latent_env = controller_parts
    controller = SteerGenPO(model, latent, base_normalization=base_statistics, latent_normalization=latent_env)
    controller.save(tmp_path / "controller.zip")
    restored = SteerGenPO.load(tmp_path / "controller.zip")
    obs = np.random.default_rng(2).normal(size=(32, 11)).astype(np.float32)
    np.testing.assert_array_equal(controller.predict(obs)[0], restored.predict(obs)[0])
    np.testing.assert_array_equal(controller.predict(obs[0])[0], restored.predict(obs[0])[0])
    assert restored.latent_rule == "steer" and restored.latent_mdp.latent_bound == controller.latent_mdp.latent_bound


def test_bundle_errors(controller_parts, tmp_path):
    model, _, latent, _ = controller_parts
    controller = SteerGenPO(model, latent)
    with pytest.raises(FileNotFoundError, match="no SteerGenPO bundle"):
        SteerGenPO.load(tmp_path / "nothing.zip")
    controller.save(tmp_path / "good.zip")
    data = (tmp_path / "good.zip").read_bytes()
    (tmp_path / "truncated.zip").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="truncated or corrupt"):
        SteerGenPO.load(tmp_path / "truncated.zip")
    with zipfile.ZipFile(tmp_path / "good.zip") as source, zipfile.ZipFile(tmp_path / "future.zip", "w") as target:
        for item in source.namelist():
            content = source.read(item)
            if item == "sgpo_bundle.json":
                content = content.replace(b'"version": 3', b'"version": 99')
            target.writestr(item, content)
    with pytest.raises(ValueError, match="version 99"):
        SteerGenPO.load(tmp_path / "future.zip")
    with pytest.raises(ValueError, match="observation"):
        controller.predict(np.zeros(5, dtype=np.float32))
    with pytest.raises(ValueError, match="NaN"):
        controller.predict(np.full(11, np.nan, dtype=np.float32))
    other = PPO("MlpPolicy", LatentSteerVecEnv(make_vec_env("Hopper-v5", n_envs=1), model, latent_bound=1.0))
    SteerGenPO(model, other)  # bound taken from the latent policy
    with pytest.raises(ValueError, match="latent action space"):
        SteerGenPO(model, other, latent_bound=3.0)


def _npz(arrays) -> bytes:
    import io

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _tensors_with(data: bytes, change) -> bytes:
    from safetensors.torch import load, save

    state = load(data)
    name = sorted(state)[0]
    state[name] = change(state[name])
    return save(state)


def rewrite_bundle(source, target, replace: dict, drop=()):
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            if name not in drop:
                new.writestr(name, replace.get(name, old.read(name)))
        for name, content in replace.items():
            if name not in old.namelist():
                new.writestr(name, content)


@pytest.mark.parametrize(
    "member",
    [
        "sgpo_bundle.json",
        "base_policy.safetensors",
        "latent_policy.safetensors",
        "base_normalization.npz",
        "latent_normalization.npz",
    ],
)
def test_a_payload_in_any_bundle_member_is_refused_without_running(controller_parts, tmp_path, member):
    model, base_statistics, latent, latent_env = controller_parts
    SteerGenPO(model, latent, base_normalization=base_statistics, latent_normalization=latent_env).save(tmp_path / "good.zip")
    sentinel = tmp_path / "code_ran"
    rewrite_bundle(tmp_path / "good.zip", tmp_path / "evil.zip", {member: payload(sentinel)})
    with pytest.raises(ValueError, match=member.split(".")[0] if member != "sgpo_bundle.json" else "bundle"):
        SteerGenPO.load(tmp_path / "evil.zip", device="cpu")
    assert not sentinel.exists()


def version_one_bundle(controller: SteerGenPO, path, base_member: bytes | None = None) -> None:
    """A bundle as version 1 wrote them: SB3 policy pickles beside the JSON settings."""
    import io

    members = {
        "sgpo_bundle.json": json.dumps(
            {"format": "sgpo-steergenpo-bundle", "version": 1, "latent_bound": 3.0, "latent_mode": "steer"}
        )
    }
    for name, policy in (("base_policy.pt", controller.base_policy), ("latent_policy.pt", controller.latent_policy)):
        buffer = io.BytesIO()
        policy.save(buffer)
        members[name] = buffer.getvalue()
    if base_member is not None:
        members["base_policy.pt"] = base_member
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)


def test_version_one_bundles_load_only_through_the_trusted_path(controller_parts, tmp_path):
    model, _, latent, _ = controller_parts
    controller = SteerGenPO(model, latent, device="cpu")
    version_one_bundle(controller, tmp_path / "v1.zip")
    with pytest.raises(ValueError, match="allow_pickle=True"):
        SteerGenPO.load(tmp_path / "v1.zip")
    restored = SteerGenPO.load(tmp_path / "v1.zip", allow_pickle=True)
    obs = np.random.default_rng(3).normal(size=(16, 11)).astype(np.float32)
    np.testing.assert_array_equal(restored.predict(obs)[0], controller.predict(obs)[0])
    restored.save(tmp_path / "v2.zip")  # re-saved: version 2, loads without pickles
    np.testing.assert_array_equal(SteerGenPO.load(tmp_path / "v2.zip").predict(obs)[0], controller.predict(obs)[0])
    sentinel = tmp_path / "code_ran"
    version_one_bundle(controller, tmp_path / "evil_v1.zip", payload(sentinel))
    with pytest.raises(ValueError, match="version-1"):
        SteerGenPO.load(tmp_path / "evil_v1.zip")
    assert not sentinel.exists()


@pytest.mark.parametrize(
    "settings, message",
    [
        ("[1, 2]", "not a SteerGenPO bundle"),
        ('{"format": "sgpo-steergenpo-bundle", "version": 2}', "lacks"),
        ('{"format": "sgpo-steergenpo-bundle", "version": 2.0}', "version 2.0"),
        ('{"format": "sgpo-steergenpo-bundle", "version": true}', "version True"),
        ('{"format": "sgpo-steergenpo-bundle", "version": 1.0}', "version 1.0"),
    ],
)
def test_bundle_settings_that_are_not_the_format_are_refused(controller_parts, tmp_path, settings, message):
    model, _, latent, _ = controller_parts
    SteerGenPO(model, latent).save(tmp_path / "good.zip")
    rewrite_bundle(tmp_path / "good.zip", tmp_path / "bad.zip", {"sgpo_bundle.json": settings})
    with pytest.raises(ValueError, match=message):
        SteerGenPO.load(tmp_path / "bad.zip")


def test_bundle_members_truncated_or_missing_are_refused(controller_parts, tmp_path):
    model, base_statistics, latent, latent_env = controller_parts
    SteerGenPO(model, latent, base_normalization=base_statistics, latent_normalization=latent_env).save(tmp_path / "good.zip")
    with zipfile.ZipFile(tmp_path / "good.zip") as archive:
        tensors = archive.read("base_policy.safetensors")
    rewrite_bundle(tmp_path / "good.zip", tmp_path / "cut.zip", {"base_policy.safetensors": tensors[: len(tensors) // 2]})
    with pytest.raises(ValueError, match="base_policy"):
        SteerGenPO.load(tmp_path / "cut.zip")
    rewrite_bundle(tmp_path / "good.zip", tmp_path / "no_normalizer.zip", {}, drop=("latent_normalization.npz",))
    with pytest.raises(ValueError, match="latent"):
        SteerGenPO.load(tmp_path / "no_normalizer.zip")


@pytest.mark.parametrize(
    "member, change, message",
    [
        ("base_policy.safetensors", lambda t: t.fill_(float("nan")), "NaN or inf"),
        ("latent_policy.safetensors", lambda t: t.fill_(float("inf")), "NaN or inf"),
        ("base_policy.safetensors", lambda t: t.to(th.int32), "int32"),
        ("latent_policy.safetensors", lambda t: t[:1], "tensor"),
    ],
)
def test_bundles_with_weights_that_cannot_act_are_refused(controller_parts, tmp_path, member, change, message):
    model, base_statistics, latent, latent_env = controller_parts
    SteerGenPO(model, latent, base_normalization=base_statistics, latent_normalization=latent_env).save(tmp_path / "good.zip")
    with zipfile.ZipFile(tmp_path / "good.zip") as archive:
        data = archive.read(member)
    rewrite_bundle(tmp_path / "good.zip", tmp_path / "bad.zip", {member: _tensors_with(data, lambda t: change(t.clone()))})
    with pytest.raises(ValueError, match=message):
        SteerGenPO.load(tmp_path / "bad.zip")


@pytest.mark.parametrize(
    "change, message",
    [
        ({"mean": np.full(11, np.nan)}, "finite"),
        ({"var": -np.ones(11)}, ">= 0"),
        ({"var": np.full(11, np.inf)}, "finite"),
        ({"clip_obs": np.array(-1.0)}, "clip_obs"),
        ({"epsilon": np.array(0.0)}, "epsilon"),
        ({"mean": np.zeros(11, dtype=np.int64)}, "float arrays"),
    ],
)
def test_bundles_with_statistics_that_cannot_normalise_are_refused(controller_parts, tmp_path, change, message):
    model, base_statistics, latent, latent_env = controller_parts
    SteerGenPO(model, latent, base_normalization=base_statistics, latent_normalization=latent_env).save(tmp_path / "good.zip")
    with zipfile.ZipFile(tmp_path / "good.zip") as archive:
        arrays = dict(np.load(__import__("io").BytesIO(archive.read("base_normalization.npz"))))
    rewrite_bundle(tmp_path / "good.zip", tmp_path / "bad.zip", {"base_normalization.npz": _npz({**arrays, **change})})
    with pytest.raises(ValueError, match=message):
        SteerGenPO.load(tmp_path / "bad.zip")


def test_a_normaliser_the_record_does_not_list_is_refused_not_dropped(controller_parts, tmp_path):
    model, base_statistics, latent, latent_env = controller_parts
    SteerGenPO(model, latent, base_normalization=base_statistics, latent_normalization=latent_env).save(tmp_path / "good.zip")
    with zipfile.ZipFile(tmp_path / "good.zip") as archive:
        settings = json.loads(archive.read("sgpo_bundle.json"))
    rewrite_bundle(
        tmp_path / "good.zip", tmp_path / "bad.zip", {"sgpo_bundle.json": json.dumps({**settings, "normalizers": []})}
    )
    with pytest.raises(ValueError, match="does not list"):
        SteerGenPO.load(tmp_path / "bad.zip")


def test_a_bundle_member_larger_than_its_bound_is_refused_before_it_is_read(controller_parts, tmp_path, monkeypatch):
    import sgpo_sb3.steer.bundle as steer_genpo

    model, _, latent, _ = controller_parts
    SteerGenPO(model, latent).save(tmp_path / "good.zip")
    monkeypatch.setattr(steer_genpo, "MAX_JSON_BYTES", 100)  # the record is larger than this
    with pytest.raises(ValueError, match=r"sgpo_bundle.json is [\d,]+ bytes uncompressed"):
        SteerGenPO.load(tmp_path / "good.zip")


def test_bundle_save_onto_a_directory_leaves_nothing(controller_parts, tmp_path):
    model, _, latent, _ = controller_parts
    (tmp_path / "taken.zip").mkdir()
    with pytest.raises(IsADirectoryError):
        SteerGenPO(model, latent).save(tmp_path / "taken.zip")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken.zip"]


@pytest.mark.parametrize(
    "policy, change, message",
    [
        ("base_policy", {"net_arch": {"pi": [100_000, 100_000], "vf": [64]}}, "layer widths"),
        ("base_policy", {"net_arch": {"pi": [20_000, 20_000], "vf": [64]}}, "bytes of tensors"),
        ("base_policy", {"flow_steps": 10**9}, "flow_steps"),
        ("latent_policy", {"net_arch": {"pi": [-5], "vf": [64]}}, "layer widths"),
    ],
)
def test_bundle_kwargs_that_declare_huge_networks_are_refused_before_building_them(
    controller_parts, tmp_path, policy, change, message
):
    """A bundle's JSON could make the loader allocate gigabytes before its tensor check: bounded first."""
    import json as _json

    model, _, latent, _ = controller_parts
    SteerGenPO(model, latent).save(tmp_path / "good.zip")
    with zipfile.ZipFile(tmp_path / "good.zip") as archive:
        record = _json.loads(archive.read("sgpo_bundle.json"))
    record[policy]["kwargs"].update(change)
    rewrite_bundle(tmp_path / "good.zip", tmp_path / "bad.zip", {"sgpo_bundle.json": _json.dumps(record)})
    with pytest.raises(ValueError, match=message):
        SteerGenPO.load(tmp_path / "bad.zip")


@pytest.mark.parametrize("run", ["sgpo_envs-Velocity-Flat-H1-v1_1", "sgpo_envs-Velocity-Flat-H1-v1_2"])
def test_shipped_version_2_bundles_load_with_their_rule(run):
    """Bundles written before the rule's key was renamed (version 2: ``latent_mode``) read as they were written."""
    bundle = Path(__file__).resolve().parents[2] / "pretrained" / "steergenpo" / run / "steergenpo.zip"
    with zipfile.ZipFile(bundle) as archive:
        record = json.loads(archive.read("sgpo_bundle.json"))
    assert record["version"] == 2 and "latent_rule" not in record
    assert SteerGenPO.load(bundle, device="cpu").latent_rule == record["latent_mode"]


def test_a_saved_bundle_names_its_rule_latent_rule(tmp_path):
    controller = SteerGenPO(
        make_genpo("Pendulum-v1"),
        PPO("MlpPolicy", LatentSteerVecEnv(make_vec_env("Pendulum-v1"), make_genpo("Pendulum-v1"))),
        latent_rule="zero",
    )
    controller.save(tmp_path / "bundle.zip")
    with zipfile.ZipFile(tmp_path / "bundle.zip") as archive:
        record = json.loads(archive.read("sgpo_bundle.json"))
    assert record["version"] == 3 and record["latent_rule"] == "zero" and "latent_mode" not in record
    assert SteerGenPO.load(tmp_path / "bundle.zip").latent_rule == "zero"
