"""Can the default nets represent a configuration at all? Supervised checks on an episode file.

``encoder``: the conv encoder regresses the true position (each coordinate standardised);
``broadcast`` / ``deconv``: the decoder draws frames from the true position. The last 2,000
frames are held out. If these fit quickly while the ELBO does not, the nets are not the limit.

    python benchmarks/supervised_nets.py runs/demo_reacher/data/episodes.npz encoder
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from newtonian_vae.data.episodes import load
from newtonian_vae.envs import make
from newtonian_vae.models.nets import ConvEncoder, DeconvDecoder, SpatialBroadcastDecoder

HELD_OUT = 2000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path, help="episodes (.npz)")
    ap.add_argument("net", choices=["encoder", "broadcast", "deconv"])
    ap.add_argument("--iterations", type=int, default=1500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--grid", type=int, default=8, help="spatial-broadcast grid side (model.broadcast_grid)")
    ap.add_argument("--channels", type=int, default=32, help="net width (model.channels)")
    args = ap.parse_args()
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    torch.set_num_threads(1)

    episodes = load(args.data)
    env = make(episodes.env)
    dim = len(env.position_names)
    env.close()
    frames = episodes.frames.reshape(-1, *episodes.frames.shape[2:])
    pos = episodes.states[..., :dim].reshape(-1, dim)
    pos = (pos - pos.mean(0)) / pos.std(0)
    mean = torch.from_numpy(frames[:4000].astype(np.float32).mean(0) / 255).permute(2, 0, 1)
    n = len(frames)
    test = np.arange(n - HELD_OUT, n)[::4]

    def batch(idx):
        x = torch.from_numpy(frames[idx]).permute(0, 3, 1, 2).float() / 255
        return x, torch.from_numpy(pos[idx]).float()

    if args.net == "encoder":
        net = ConvEncoder(dim, args.channels)
        loss_of = lambda x, y: ((net((x - mean) / 0.1)[0] - y) ** 2).mean(0)  # noqa: E731
    else:
        net = (
            SpatialBroadcastDecoder(dim, args.channels, 64, args.grid)
            if args.net == "broadcast"
            else DeconvDecoder(dim, args.channels)
        )
        loss_of = lambda x, y: ((mean + net(y) - x) ** 2).mean()  # noqa: E731
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    start = time.perf_counter()
    for it in range(args.iterations):
        loss = loss_of(*batch(rng.integers(0, n - HELD_OUT, 64))).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        if it % 250 == 0 or it == args.iterations - 1:
            with torch.no_grad():
                x, y = batch(test)
                what = "position MSE per coordinate (variance units)" if args.net == "encoder" else "pixel MSE"
                print(
                    f"iteration {it}: held-out {what} {np.array2string(loss_of(x, y).numpy(), precision=4)}"
                    f" ({time.perf_counter() - start:.0f} s)"
                )
    if args.net != "encoder":
        print(f"mean image alone: pixel MSE {((mean - batch(test)[0]) ** 2).mean().item():.4f}")


if __name__ == "__main__":
    main()
