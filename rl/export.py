"""Export of a trained actor together with its observation normaliser, as a torch.export program (.pt2).

torch 2.13 deprecates TorchScript, and it writes ONNX (the format many robot deploy stacks load) only
with the `onnx` and `onnxscript` packages, which stridelab does not depend on. A .pt2 program is
torch's own successor to TorchScript: it needs nothing beyond torch to write or load, raises no
deprecation warning, and is what torch's ONNX exporter and AOTInductor take as input.

    export("runs/x/checkpoint.pt", "policy.pt2")
    extra = {"layout.json": "", "algo": ""}
    policy = torch.export.load("policy.pt2", extra_files=extra).module()   # no stridelab needed
    action = policy(obs)            # obs: (batch, actor_obs_dim) float32, raw (unnormalised)

The archive carries the layout as JSON (extra file "layout.json") and the algorithm name ("algo").
`load_exported_policy` reads a .pt2 file as well as a TorchScript file of earlier exports, and gives
a module with `layout_json` and `algo` attributes either way.
"""
from __future__ import annotations

import io
import json
import os
import warnings
import zipfile
from pathlib import Path

import torch

from . import checkpoint as ckpt
from .networks import Actor, DeployedPolicy, GaussianActor
from .normalizer import IdentityNormalizer, RunningNormalizer

SUFFIX = ".pt2"
EXTRA_FILES = ("layout.json", "algo")


def _checkpoint_file(path: str | Path) -> Path:
    path = Path(path)
    return path / ckpt.CHECKPOINT_NAME if path.is_dir() else path


def policy_from_state(s: dict) -> DeployedPolicy:
    """The deterministic deployable policy (normaliser + actor) of a loaded td3 or ppo checkpoint."""
    kwargs = dict(s["actor_kwargs"])
    actor = (Actor if s["algo"] == "td3" else GaussianActor)(**kwargs)
    actor.load_state_dict(s["actor"])
    norm_cls = RunningNormalizer if s["config"].get("normalize_obs", True) else IdentityNormalizer
    norm = norm_cls(kwargs["obs_dim"])
    norm.load_state_dict(s["actor_normalizer"])
    return DeployedPolicy(norm, actor).eval()


def policy_from_checkpoint(checkpoint_path: str | Path) -> DeployedPolicy:
    """The deterministic deployable policy of a td3 or ppo checkpoint (a checkpoint.pt or its
    training folder), on CPU. Reads only the policy checkpoint, never the resume state."""
    return policy_from_state(ckpt.load(_checkpoint_file(checkpoint_path), map_location="cpu", mmap=True))


def export(checkpoint_path: str | Path, out_path: str | Path) -> Path:
    """Write the policy of `checkpoint_path` (a checkpoint.pt or its training folder) to `out_path`,
    which must end in .pt2. The batch dimension is dynamic (any batch size >= 1)."""
    out_path = Path(out_path)
    if out_path.suffix != SUFFIX:
        raise ValueError(f"the export file '{out_path}' must end in {SUFFIX} (a torch.export program)")
    s = ckpt.load(_checkpoint_file(checkpoint_path), map_location="cpu", mmap=True)
    policy = policy_from_state(s)
    example = torch.zeros(2, s["actor_kwargs"]["obs_dim"])   # 2, not 1: a batch of 1 would be specialised
    with torch.no_grad():
        program = torch.export.export(policy, (example,), dynamic_shapes=({0: torch.export.Dim("batch", min=1)},))
    buf = io.BytesIO()
    torch.export.save(program, buf, extra_files={"layout.json": json.dumps(s["layout"]), "algo": s["algo"]})
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(f".{out_path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(buf.getvalue())
    os.replace(tmp, out_path)
    return out_path


class ExportedPolicy(torch.nn.Module):
    """A loaded export: raw actor observation (batch, dim) -> action, computed without gradients."""

    def __init__(self, module, layout_json: str, algo: str):
        super().__init__()
        self.module = module
        self.layout_json = layout_json
        self.algo = algo

    @property
    def layout(self) -> dict:
        return json.loads(self.layout_json)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return self.module(obs)


def is_pt2(path: str | Path) -> bool:
    try:
        with zipfile.ZipFile(path) as z:
            return any(name.endswith("/archive_format") for name in z.namelist())
    except (zipfile.BadZipFile, OSError):
        return False


def load_exported_policy(path: str | Path) -> ExportedPolicy:
    """A policy written by `export` (.pt2), or by earlier exports (TorchScript), on CPU. Raises
    FileNotFoundError for a missing file and ValueError for a file that is neither."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no exported policy at {path}")
    if is_pt2(path):
        extra = dict.fromkeys(EXTRA_FILES, "")
        with open(path, "rb") as f:
            program = torch.export.load(f, extra_files=extra)
        if not extra["layout.json"]:
            raise ValueError(f"{path} is a torch.export program without a stridelab layout")
        return ExportedPolicy(program.module(), extra["layout.json"], extra["algo"])
    try:
        with warnings.catch_warnings():   # TorchScript files of earlier exports; torch.jit is deprecated
            warnings.simplefilter("ignore", DeprecationWarning)
            module = torch.jit.load(str(path), map_location="cpu")
        return ExportedPolicy(module, str(module.layout_json), str(getattr(module, "algo", "")))
    except Exception as exc:
        raise ValueError(f"{path} is neither a .pt2 export nor a TorchScript export "
                         f"({exc.__class__.__name__})") from None
