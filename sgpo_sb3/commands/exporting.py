"""``sgpo export``: the deterministic controller as one ONNX or TorchScript file (raw observation in)."""

import argparse
import zipfile
from pathlib import Path

from sgpo_sb3.commands.arguments import Command, add_trust_flag
from sgpo_sb3.zoo.configs import ALGORITHMS
from sgpo_sb3.zoo.runs import run_algo, run_model, run_vecnormalize
from sgpo_sb3.zoo.steering import TRUST_FLAG, controller_from_steer_run


def export(args: argparse.Namespace) -> Path:
    """SteerGenPO (its bundle's rule, or a run's steer rule) or GenPO-zero of the source, as one file."""
    from sgpo_sb3.common.export import export_genpo

    source = Path(args.source)
    if source.is_dir():
        if args.env is None:
            raise ValueError(f"{source} is a run folder: give its --env")
        algo = run_algo(source)
        if algo == "steergenpo":
            return controller_from_steer_run(source, args.env, args.trust_pickles)[0].export(args.output, args.format)
        if algo != "genpo":
            raise ValueError(f"{source} is a {algo!r} run; export takes genpo and steergenpo runs (a PPO policy is SB3's own)")
        model = run_model(source, args.env)
        return export_genpo(
            ALGORITHMS["genpo"][0].load(model, device="cpu"),
            args.output,
            args.format,
            run_vecnormalize(source, args.env, model),
        )
    if not source.is_file():
        raise FileNotFoundError(f"nothing to export at {source}")
    try:
        with zipfile.ZipFile(source) as archive:
            is_bundle = "sgpo_bundle.json" in archive.namelist()
    except zipfile.BadZipFile:
        raise ValueError(f"{source} is not a zip file (a SteerGenPO bundle or an SB3 model zip), or it is truncated") from None
    if is_bundle:
        from sgpo_sb3 import SteerGenPO

        return SteerGenPO.load(source, device="cpu").export(args.output, args.format)
    if not args.trust_pickles:
        raise ValueError(
            f"{source} is not a SteerGenPO bundle (no sgpo_bundle.json): as an SB3 model zip it is unpickled, which can run "
            f"code; pass {TRUST_FLAG} if you trust it"
        )
    return export_genpo(ALGORITHMS["genpo"][0].load(source, device="cpu"), args.output, args.format, args.normalization)


def add_export_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", type=Path, help="a SteerGenPO bundle, a GenPO model zip, or a genpo / steergenpo run folder")
    parser.add_argument("--env", default=None, help="the env id (needed for a run folder)")
    parser.add_argument("--format", choices=["onnx", "torchscript"], default="onnx")
    parser.add_argument(
        "--normalization", type=Path, default=None, help="a GenPO model zip's VecNormalize statistics (trusted pickle)"
    )
    parser.add_argument("-o", "--output", type=Path, required=True)
    add_trust_flag(parser)


EXPORTING = (
    Command(
        "export",
        "the deterministic controller as one ONNX or TorchScript file (raw observation in)",
        add_export_arguments,
        lambda args, rest: print(f"wrote {export(args)}"),
    ),
)
