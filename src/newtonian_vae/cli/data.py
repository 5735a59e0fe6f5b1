"""``nvae collect`` (random rollouts, scripted demonstrations) and ``nvae import`` (recorded episodes)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..envs import names
from ..errors import UserError
from .common import add_seed, command, data_target, image_size, nonneg_float, positive_int


def add_collect(sub) -> None:
    c = command(sub, "collect")
    c.add_argument("env", help=f"environment: {', '.join(names())}")
    c.add_argument("--episodes", type=positive_int, default=200, help="number of episodes")
    c.add_argument("--steps", type=positive_int, default=100, help="actions per episode (frames = steps + 1)")
    c.add_argument(
        "--action-hold",
        type=positive_int,
        default=1,
        metavar="K",
        help="apply each random action for K steps (default: 1, a new action every step)",
    )
    c.add_argument(
        "--limit-margin",
        type=nonneg_float,
        default=0.0,
        metavar="D",
        help="within D of a position bound (radians for the reacher), point the random action away from it "
        "(default: 0, off)",
    )
    c.add_argument(
        "--demos",
        type=positive_int,
        default=None,
        metavar="N",
        help="record N scripted demonstrations instead of random rollouts (reacher)",
    )
    c.add_argument(
        "--image-size",
        type=image_size,
        default=None,
        help="square frames of this many pixels, a multiple of 16 (default: the environment's, 64); a run "
        "trained on them renders its control goals at the same size",
    )
    c.add_argument("--out", required=True, type=Path, help="output directory (episodes.npz is written in it)")
    c.add_argument("--overwrite", action="store_true", help="replace an existing episodes.npz")
    add_seed(c)
    c.set_defaults(handler=collect)


def collect(args: argparse.Namespace) -> int:
    from ..data.collect import random_rollouts
    from ..data.demos import record_demonstrations
    from ..eval.plots import frame_grid
    from ..workflow import make_env

    target = data_target(args)
    env = make_env(args.env, args.image_size)
    try:
        t0 = time.time()
        if args.demos:
            try:
                episodes = record_demonstrations(env, args.demos, args.steps, args.seed, progress=not args.no_progress)
            except NotImplementedError as e:
                raise UserError(f"--demos: {e}") from None
        else:
            episodes = random_rollouts(
                env, args.episodes, args.steps, args.seed, not args.no_progress, args.action_hold, args.limit_margin
            )
        seconds = time.time() - t0
    finally:
        env.close()
    episodes.save(target)
    n = episodes.num_episodes * args.steps
    kind = "demonstrations" if args.demos else "episodes"
    print(f"wrote {target}: {episodes.num_episodes} {kind} x {args.steps} steps ({n / seconds:.0f} steps+renders/s)")
    if args.demos:
        frame_grid(
            episodes.frames[0],
            target.parent / "demonstration_0.png",
            title=f"{args.env}: demonstration 0 (data seed {args.seed}), {args.steps} steps, "
            "left to right, top to bottom",
        )
        print(f"first demonstration as a frame grid: {target.parent / 'demonstration_0.png'}")
    return 0


def add_import(sub) -> None:
    im = command(sub, "import")
    im.add_argument(
        "src",
        type=Path,
        help='folder with meta.json ({"dt": seconds}) and one subfolder per episode holding frames/ '
        "(T+1 images of one size, in the order of the number in their names: 0.png, 1.png, ..., 10.png) and "
        "actions.npy or actions.csv (T rows)",
    )
    im.add_argument(
        "--minari", action="store_true", help="SRC is a Minari dataset (local id or folder) of RGB image observations"
    )
    im.add_argument(
        "--lerobot",
        action="store_true",
        help="SRC is a local LeRobot dataset folder (codebase_version v2.0, v2.1 or v3.0: meta/info.json, data/, "
        "videos/); dt = 1 / fps; row t's action is applied between frames t and t + 1, so each episode's last "
        "action is dropped (needs pip install newtonian-vae[lerobot])",
    )
    im.add_argument("--camera", metavar="KEY", help="with --lerobot: the video feature to read (default: the only one)")
    im.add_argument("--action-key", metavar="KEY", help="with --lerobot: the action feature (default: action)")
    im.add_argument(
        "--state-key",
        metavar="KEY",
        help="with --lerobot: the feature kept as the state the latent is scored against (default: "
        "observation.state when present, else no state)",
    )
    im.add_argument("--dt", type=float, help="with --minari: seconds between frames (Minari stores none)")
    im.add_argument("--out", type=Path, required=True, help="data directory to write episodes.npz into")
    im.add_argument(
        "--crop", help="x0,y0,x1,y1: crop every frame to this box (pixels) before the resize to --image-size"
    )
    im.add_argument(
        "--image-size",
        type=image_size,
        default=64,
        help="square frames of this many pixels (area averaging), a multiple of 16 (default: 64)",
    )
    im.add_argument("--length", type=positive_int, help="cut episodes into consecutive pieces of this many steps")
    im.add_argument(
        "--split-at-gaps",
        action="store_true",
        help="start a new episode at each gap in the frame numbers (0-4, 6-12) instead of refusing; actions are "
        "indexed by frame number (row k between the first number + k and + k + 1), those touching a missing frame "
        "are dropped",
    )
    im.add_argument("--overwrite", action="store_true", help="replace an existing episodes.npz")
    add_seed(im)
    im.set_defaults(handler=import_)


def import_(args: argparse.Namespace) -> int:
    from ..data.importer import import_folder, import_minari, parse_crop

    if args.minari and args.lerobot:
        raise UserError("--minari and --lerobot: give one source format")
    for flag in ("camera", "action_key", "state_key"):
        if getattr(args, flag) is not None and not args.lerobot:
            raise UserError(f"--{flag.replace('_', '-')} goes with --lerobot")
    if args.split_at_gaps and (args.minari or args.lerobot):
        raise UserError(
            f"--split-at-gaps goes with a folder of frames, not {'--minari' if args.minari else '--lerobot'}"
        )
    if args.dt is not None and not args.minari:
        where = "its meta/info.json's fps" if args.lerobot else "its meta.json"
        raise UserError(
            f"--dt goes with --minari (a {'LeRobot dataset' if args.lerobot else 'folder'} gives dt in {where})"
        )
    target = data_target(args)
    crop = parse_crop(args.crop)
    t0 = time.time()
    notes: list[str] = []
    state = "no true state"
    if args.minari:
        episodes = import_minari(str(args.src), args.dt, crop, args.length, args.image_size)
    elif args.lerobot:
        from ..data.lerobot import import_lerobot

        episodes, read = import_lerobot(
            Path(args.src), args.camera, args.action_key or "action", args.state_key, crop, args.length, args.image_size
        )
        ds = episodes.states.shape[-1]
        state = f"states from {read['state_key']} ({ds} numbers)" if read["state_key"] else state
        notes.append(f"LeRobot {read['version']}: frames from {read['camera']}, actions from {read['action_key']}")
    else:
        episodes = import_folder(
            Path(args.src), crop, args.length, args.image_size, split_at_gaps=args.split_at_gaps, notes=notes
        )
    for note in notes:
        print(f"nvae import: note: {note}", file=sys.stderr)
    episodes.save(target)
    n, t = episodes.frames.shape[:2]
    print(
        f"wrote {target}: {n} episodes x {t - 1} steps, {episodes.action_dim}-D actions, dt {episodes.dt:g} s, "
        f"frames {episodes.image_size}x{episodes.image_size}, {state} ({time.time() - t0:.1f} s)"
    )
    return 0
