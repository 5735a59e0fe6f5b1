"""Milliseconds per part of one training step of the default recipes, on one thread.

    python benchmarks/profile_step.py                     # profile this checkout's code
    python benchmarks/profile_step.py --against REF       # also REF's code (a git commit), interleaved
    python benchmarks/profile_step.py --against REF --set train.channels_last=true   # this code with a setting
    python benchmarks/profile_step.py --variant compile   # this code against itself with a change tried

Each part is timed on its own with the real shapes of a default batch (32 windows of 6 frames):
the data windows (``WindowSampler``), the input (uint8 frames to normalised floats), the encoder,
the transition prior (``horizon`` predictions), the decoder, the likelihood and KL terms, the
logged metrics, each forward alone and forward + backward; then the real step as the training
loop runs it (``loss``, ``backward``, the gradient clip, Adam) and the whole step's frames/s.
Every figure is a median over ``--repeats`` calls in each of ``--rounds`` rounds (the median of
the rounds' medians). With ``--against`` the calls alternate between REF's code (imported from
a copy of its ``src/newtonian_vae`` under another package name) and this checkout's (A, B, B, A,
...) in one process, and the table gives each part's ratio, so that the load of a shared machine
falls on both alike. Writes ``benchmarks/profile_step.json`` (``--out``) and its section of
``docs/benchmarks.md`` (``--doc``; the rest of the file is kept).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench import machine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ("reacher", "point_mass")

#: The parts in table order: name -> what it times.
PARTS = {
    "windows": "one batch from WindowSampler.epoch (index and gather the uint8 windows)",
    "input": "uint8 (B, L, H, W, 3) to normalised float images (encode_windows' input)",
    "encoder": "ConvEncoder on the B x L normalised frames",
    "transition": "the horizon's predictions of the transition prior f",
    "decoder": "the decoder on each prediction's B x (L - 1 - horizon) latents (plus the mean image)",
    "likelihood": "log p(I | x) of the decoded frames (given the decoder's output)",
    "kl": "KL(q || p) of each prediction and the standard-normal KL",
    "metrics": "the logged metrics (batch_health, A, B, C of the last prediction, .item())",
    "loss (forward)": "model.loss: every forward part above in one call",
    "backward": "loss.backward()",
    "grad clip": "clip_grad_norm_ (grad_clip 100)",
    "optimizer": "zero_grad and Adam.step",
    "whole step": "next batch, loss, zero_grad, backward, clip, Adam, summing the metrics (the epoch loop's body)",
}


def label() -> str:
    """This checkout's short commit, ``+changes`` when its ``src`` differs from the commit."""
    git = lambda *a: subprocess.run(["git", "-C", str(ROOT), *a], capture_output=True, text=True).stdout  # noqa: E731
    return git("rev-parse", "--short", "HEAD").strip() + ("+changes" if git("status", "--porcelain", "src") else "")


def load(ref: str | None, tmp: Path):
    """The package ``newtonian_vae`` of this checkout, or of commit ``ref`` as ``nvae_ref_<ref>``."""
    if ref is None:
        return importlib.import_module("newtonian_vae")
    name = "nvae_ref_" + "".join(ch if ch.isalnum() else "_" for ch in ref)
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", ref, "src/newtonian_vae"], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(tmp)], input=archive, check=True)
    (tmp / "src" / "newtonian_vae").rename(tmp / name)
    sys.path.insert(0, str(tmp))
    return importlib.import_module(name)


class Code:
    """One version of the code, set up on one recipe's data: its model, optimizer, sampler and a
    fixed batch, with every part as a callable."""

    def __init__(self, pkg, env: str, data, seed: int = 0, overrides: dict | None = None):
        m = lambda sub: importlib.import_module(f"{pkg.__name__}.{sub}")  # noqa: E731
        pipeline, models, windows = m("pipeline"), m("models"), m("train.windows")
        self.base, self.codec = m("models.base"), m("models.codec")
        cfg = pipeline.run_config(data, Path("profile"), pipeline.PRESETS[env]["default"], seed, "cpu", overrides)
        self.t_cfg = cfg.train
        torch.manual_seed(seed)
        self.model = models.build_model(cfg)
        self.model.prepare(torch.from_numpy(data.frames.reshape(-1, *data.frames.shape[2:])))
        self.model.train()  # every parameter trains (as after a transition warm-up)
        self.opt = torch.optim.Adam(self.model.parameters(), lr=self.t_cfg.lr)
        self.sampler = windows.WindowSampler(data, self.t_cfg.window, self.t_cfg.batch_size)
        self.rng = np.random.default_rng(seed)
        self.batches = self._batches()
        self.batch = next(self.batches)
        self.c = self.model.config
        self.length = self.batch.frames.shape[1]
        with torch.no_grad():
            mean, std, self.images = self.model.encode_windows(self.batch.frames)
        self.mean, self.std = mean.requires_grad_(), std.requires_grad_()
        n_pred = self.length - 1 - self.c.horizon
        self.z = torch.randn(self.c.horizon, len(self.mean) * n_pred, self.model.latent_dim, requires_grad=True)
        with torch.no_grad():
            self.decoded = [self.model.decode(z) for z in self.z]
        for d in self.decoded:
            d.requires_grad_()
        self.normalised = ((self.images.flatten(0, 1) - self.model.mean_image) / self.model.input_scale).detach()

    def _batches(self):
        while True:
            yield from self.sampler.epoch(self.rng)

    # The parts: each returns a scalar to differentiate (``None``: no backward).
    def windows(self):
        next(self.batches)

    def input(self):
        images = self.base.to_float_images(self.batch.frames.flatten(0, 1))
        (images - self.model.mean_image) / self.model.input_scale

    def encoder(self):
        mean, log_std = self.model.encoder(self.normalised)
        return mean.sum() + log_std.sum()

    def transition(self):
        c, x = self.c, self.mean
        x_cur = x[:, 1 : self.length - c.horizon]
        v = (x_cur - x[:, : self.length - 1 - c.horizon]) / c.dt
        u = self.batch.actions
        total = 0.0
        for k in range(c.horizon):
            mp, _ = self.model.transition(x_cur, v, u[:, 1 + k : self.length - c.horizon + k], c.dt)
            v, x_cur = (mp - x_cur) / c.dt, mp
            total = total + mp.sum()
        return total

    def decoder(self):
        return sum(self.model.decode(z).sum() for z in self.z)

    def likelihood(self):
        s = self.c.decoder_std
        targets = self.images[:, 2 : self.length - (self.c.horizon - 1)].flatten(0, 1)
        return sum((((d - targets) / s) ** 2).flatten(1).sum(-1).sum() for d in self.decoded)

    def kl(self):
        kl = self.codec.gaussian_kl
        sp = torch.full_like(self.mean[:, 0], self.c.transition_std)[:, None]
        t_next = slice(2, self.length - (self.c.horizon - 1))
        m, s = self.mean[:, t_next], self.std[:, t_next]
        total = sum(kl(m, s, m + 0.1, sp).sum() for _ in range(self.c.horizon))
        return total + kl(self.mean, self.std, torch.zeros_like(self.mean), torch.ones_like(self.std)).mean()

    def metrics(self):
        with torch.no_grad():
            x = self.mean[:, 1:4]
            a, b, cc = self.model.transition.matrices(x[:, 0], x[:, 1], self.batch.actions[:, 0])
            out = self.codec.batch_health(self.mean)
            out.update({f"A_{i}": v.item() for i, v in enumerate(a.mean(0))})
            out.update({f"B_{i}": v.item() for i, v in enumerate(b.mean(0))})
            out.update({f"C_{i}": v.item() for i, v in enumerate(cc.mean(0))})

    def step_parts(self, batch) -> dict[str, float]:
        """One real step, timed piece by piece (seconds)."""
        out, t = {}, time.perf_counter()
        loss, metrics = self.model.loss(batch, 0.5)
        out["loss (forward)"], t = time.perf_counter() - t, time.perf_counter()
        self.opt.zero_grad(set_to_none=True)
        t_zero = time.perf_counter() - t
        t = time.perf_counter()
        loss.backward()
        out["backward"], t = time.perf_counter() - t, time.perf_counter()
        torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.t_cfg.grad_clip)
        out["grad clip"], t = time.perf_counter() - t, time.perf_counter()
        self.opt.step()
        out["optimizer"] = time.perf_counter() - t + t_zero
        return out

    def whole_step(self):
        """The epoch loop's body (train/trainer.py's ``_train_epoch``) without the progress bar."""
        batch = next(self.batches)
        loss, metrics = self.model.loss(batch, 0.5)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.t_cfg.grad_clip)
        self.opt.step()
        sums = {}
        for k, v in metrics.items():
            sums[k] = sums.get(k, 0.0) + v


ISOLATED = ("windows", "input", "encoder", "transition", "decoder", "likelihood", "kl", "metrics")


def _call(fn) -> tuple[float, float | None]:
    """Seconds of one forward call of part ``fn``, and of one forward + backward (``None``: none)."""
    t = time.perf_counter()
    out = fn()
    fwd = time.perf_counter() - t
    if out is None:
        return fwd, None
    t = time.perf_counter()
    fn().backward()
    return fwd, time.perf_counter() - t


def _whole(code: Code) -> float:
    t = time.perf_counter()
    code.whole_step()
    return time.perf_counter() - t


def one_round(codes: dict[str, Code], repeats: int) -> dict[str, dict[str, dict[str, float]]]:
    """``{version: {part: {kind: median ms}}}`` over ``repeats`` calls, the versions' calls
    alternating (A, B, B, A, ...): ``forward`` and, where the part has one, ``backward`` (forward +
    backward minus forward); ``total`` for the pieces of the real step."""
    res: dict[str, dict] = {v: {} for v in codes}
    ms = lambda xs: 1e3 * statistics.median(xs)  # noqa: E731
    order = lambda i: list(codes.items())[:: 1 if i % 2 == 0 else -1]  # noqa: E731  A B, B A: neither always first
    for name in ISOLATED:
        calls = {v: [] for v in codes}
        for i in range(repeats):
            for v, code in order(i):
                calls[v].append(_call(getattr(code, name)))
        for v, code in codes.items():
            fwd, both = [c[0] for c in calls[v]], [c[1] for c in calls[v] if c[1] is not None]
            res[v][name] = {"forward": ms(fwd)}
            if both:
                res[v][name]["backward"] = ms(both) - ms(fwd)
            code.model.zero_grad(set_to_none=True)
    steps = {v: [] for v in codes}
    for i in range(repeats):
        for v, code in order(i):
            steps[v].append(code.step_parts(next(code.batches)))
    whole = {v: [] for v in codes}
    for i in range(repeats):
        for v, code in order(i):
            whole[v].append(_whole(code))
    for v in codes:
        for name in steps[v][0]:
            kind = "forward" if name == "loss (forward)" else "total"
            res[v][name] = {kind: ms([s[name] for s in steps[v]])}
        res[v]["whole step"] = {"total": ms(whole[v])}
    return res


def median_rounds(rounds: list[dict]) -> dict:
    return {p: {k: statistics.median(r[p][k] for r in rounds) for k in rounds[0][p]} for p in rounds[0]}


def data_for(env_name: str, episodes: int, steps: int, seed: int = 0):
    from newtonian_vae.data.collect import random_rollouts
    from newtonian_vae.envs import make

    env = make(env_name)
    data = random_rollouts(env, episodes, steps, seed=seed, progress=False)
    env.close()
    return data


def profile(codes: dict[str, Code], rounds: int, repeats: int, frames: int) -> dict:
    """``{version: {part: {kind: ms}}}``: the median of ``rounds`` interleaved rounds' medians."""
    one_round(codes, 2)  # warm-up: allocator, oneDNN primitives
    got = [one_round(codes, repeats) for _ in range(rounds)]
    out = {}
    for v in codes:
        table = median_rounds([g[v] for g in got])
        table["whole step"]["frames_per_s"] = frames / (table["whole step"]["total"] / 1e3)
        out[v] = table
    return out


def markdown(r: dict) -> list[str]:
    """The doc section for ``r`` (the JSON this script writes)."""
    m = r["machine"]
    versions = list(next(iter(r["recipes"].values())))
    lines = [
        HEADING,
        "",
        f"`{r['command']}` on {m['cpu']}, {m['cores']} cores, torch {m['torch']}, one thread "
        f"(`torch.set_num_threads(1)`); {m['date']}. Default recipes, batch {r['batch']}; each figure is the "
        f"median of {r['rounds']} rounds' medians of {r['repeats']} calls. Parts are timed on their own "
        "(forward; backward = forward + backward minus forward); the loss, backward, clip, Adam and whole "
        "step are the real step's. The machine was shared with other jobs, so absolute times are noisy"
        + (
            f"; the versions ran interleaved call by call in one process (A, B, B, A, ...), and the ratio "
            f"{versions[0]} / {versions[1]} (above 1: {versions[1]} is faster) is the figure to read."
            if len(versions) > 1
            else "."
        )
        + (f" {versions[-1]} ran with {', '.join(r['set'])}." if r.get("set") else ""),
        "",
    ]
    for env, tables in r["recipes"].items():
        head = "| part | " + " | ".join(f"{v} fwd ms | {v} bwd ms" for v in versions)
        head += " | ratio fwd | ratio bwd |" if len(versions) > 1 else " |"
        lines += [f"{env}:", "", head, "|---" * (1 + 2 * len(versions) + (2 if len(versions) > 1 else 0)) + "|"]
        for part in PARTS:
            row = [part]
            pv = [tables[v][part] for v in versions]
            for p in pv:
                a = p.get("forward", p.get("total"))
                b = p.get("backward")
                row += [f"{a:.2f}", "" if b is None else f"{b:.2f}"]
            if len(versions) > 1:
                for key in ("forward", "backward"):
                    x, y = (p.get(key, p.get("total") if key == "forward" else None) for p in pv)
                    row.append("" if x is None or y is None or y <= 0 else f"{x / y:.2f}")
            lines.append("| " + " | ".join(row) + " |")
        fps = " / ".join(f"{tables[v]['whole step']['frames_per_s']:.0f}" for v in versions)
        lines += ["", f"Whole step frames/s ({' / '.join(versions)}): {fps}.", ""]
    if r.get("tried"):  # kept from the earlier file: what each candidate speed-up gave
        lines += [
            "Speed-ups tried (ratio: old / new time of the part named, measured interleaved as above):",
            "",
            "| change | part | ratio | same results | kept |",
            "|---|---|---|---|---|",
        ]
        lines += [f"| {t['change']} | {t['part']} | {t['ratio']} | {t['same']} | {t['kept']} |" for t in r["tried"]]
        lines += ["", r["tried_note"], ""] if r.get("tried_note") else [""]
    return lines


def _compiled(code: Code) -> Code:
    """``code`` with its encoder and decoder compiled by ``torch.compile`` (inductor), compiled here."""
    t = time.perf_counter()
    code.model.encoder.compile()
    code.model.decoder.compile()
    code.whole_step()
    print(f"torch.compile: {time.perf_counter() - t:.0f} s to compile and run the first step", flush=True)
    return code


def _foreach_adam(code: Code) -> Code:
    code.opt = torch.optim.Adam(code.model.parameters(), lr=code.t_cfg.lr, foreach=True)
    return code


#: Candidate changes tried on this checkout's code (``--variant``), beside it in the same process.
VARIANTS = {"compile": _compiled, "foreach-adam": _foreach_adam}

HEADING = "## One training step, by part"


def with_section(doc: str, section: list[str]) -> str:
    """``doc`` with its :data:`HEADING` section (up to the next ``## `` heading or the end)
    replaced by ``section``, or ``section`` appended; the rest of ``doc`` is kept as it is."""
    lines = doc.rstrip("\n").split("\n") if doc.strip() else []
    if HEADING in lines:
        i = lines.index(HEADING)
        j = next((k for k in range(i + 1, len(lines)) if lines[k].startswith("## ")), len(lines))
        lines[i:j] = section
    else:
        lines += ["", *section]
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("--against", metavar="REF", help="also profile the code of this git commit, interleaved")
    ap.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.NAME=VALUE",
        help="a setting of this checkout's runs (as nvae train --set), e.g. train.channels_last=true",
    )
    ap.add_argument(
        "--variant", choices=sorted(VARIANTS), help="also this checkout's code with a change tried (not in the code)"
    )
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--episodes", type=int, default=12, help="episodes of random data per recipe")
    ap.add_argument("--only", choices=RECIPES, help="this recipe only")
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("profile_step.json"))
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "benchmarks.md", help="markdown file to update")
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    cmd = shlex.join(["python", "benchmarks/profile_step.py", *(sys.argv[1:] if argv is None else argv)])
    overrides = dict(x.partition("=")[::2] for x in a.overrides)
    result = {"machine": machine(), "command": cmd, "rounds": a.rounds, "repeats": a.repeats, "set": a.overrides}
    result["recipes"] = {}
    with tempfile.TemporaryDirectory() as tmp:
        this = label()
        pkgs = {this: load(None, Path(tmp))}
        if a.against:
            pkgs = {a.against: load(a.against, Path(tmp)), this: pkgs[this]}
        for env in (a.only,) if a.only else RECIPES:
            data = data_for(env, a.episodes, 100)
            codes = {v: Code(pkg, env, data, overrides=overrides if v == this else None) for v, pkg in pkgs.items()}
            if a.variant:
                codes[f"{this}+{a.variant}"] = VARIANTS[a.variant](Code(pkgs[this], env, data, overrides=overrides))
            first = next(iter(codes.values()))
            frames = first.batch.frames.shape[0] * first.batch.frames.shape[1]
            result["batch"] = f"{first.batch.frames.shape[0]} x {first.batch.frames.shape[1]} frames"
            result["recipes"][env] = profile(codes, a.rounds, a.repeats, frames)
            for v, t in result["recipes"][env].items():
                print(f"{env} {v}: whole step {t['whole step']['total']:.1f} ms", flush=True)
    result["parts"] = PARTS
    if a.out.exists() and "tried" in (previous := json.loads(a.out.read_text())):
        result |= {k: previous[k] for k in ("tried", "tried_note") if k in previous}
    a.out.write_text(json.dumps(result, indent=1) + "\n")
    section = markdown(result)
    a.doc.write_text(with_section(a.doc.read_text() if a.doc.exists() else "", section))
    print("\n".join(section))
    return 0


if __name__ == "__main__":
    sys.exit(main())
