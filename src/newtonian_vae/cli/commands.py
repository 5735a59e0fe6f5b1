"""The commands of ``nvae``, in the order ``nvae --help`` lists them: each one's line there and the
module of cli/ that declares its flags (``add_NAME``) and handles it.

Apart from those modules, which import PyTorch, so that ``nvae --help`` reads only this table and a
command's parser is built only for the command that runs."""

from __future__ import annotations

from typing import NamedTuple


class Command(NamedTuple):
    module: str  # in newtonian_vae.cli
    help: str  # the line in `nvae --help`


COMMANDS: dict[str, Command] = {
    "collect": Command("data", "record random-action rollouts"),
    "train": Command("train", "train (or resume) a model on collected episodes"),
    "eval": Command("evaluate", "latent-space figures and correlations on held-out rollouts"),
    "control": Command("evaluate", "PID control from pixels to random goal images"),
    "config": Command("evaluate", "the settings a run of ENV gets, and where each value comes from"),
    "demo": Command("experiments", "collect -> train -> eval -> control on a CPU budget"),
    "compare": Command("experiments", "every model on the same data: the controllability contrast"),
    "sweep": Command("experiments", "train K seeds on the same data; table of quality per seed"),
    "imitate": Command("imitation", "imitation from demonstrations: switching P-controllers, LSTM, GAIL (Table 1)"),
    "reproduce": Command("experiments", "every figure and table of the paper, run or reused, in one report"),
    "export": Command("export", "the encoder as ONNX or TorchScript plus policy.json, for a robot stack"),
    "import": Command("data", "recorded episodes (frames and actions, no true state) into DATA"),
    "dmp": Command("imitation", "path following with a DMP in the latent space, from pixels (Fig. 7)"),
    "segment": Command(
        "imitation", "goals and a segmentation of recorded episodes by the mixture of P-controllers (Fig. 6)"
    ),
}
