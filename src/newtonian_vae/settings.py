"""One place that resolves a run's settings, and records where each value came from.

Layers, merged in this order (a later one wins):

1. ``default``: the dataclass defaults (:class:`NewtonianConfig`, :class:`E2CConfig`,
   :class:`VAEConfig`, :class:`TrainConfig`);
2. ``environment ENV``: the environment's profile (:data:`ENV_SETTINGS`);
3. ``preset NAME``: a named profile, the same names for every command: ``default`` and ``tiny``
   (a budget: epochs and the KL schedule, with the data and control budget of :data:`PRESETS`)
   or ``small-data`` (Appendix B's settings for recorded robot data, :func:`~.presets.small_data`);
4. ``flag``: the command's flags that were given (``--epochs``, ``--seed``, ...);
5. ``--set``: ``SECTION.NAME=VALUE`` overrides.

Keys are ``SECTION.NAME`` (``train.epochs``, ``newtonian.transition_std``), ``codec.NAME`` for an
encoder / decoder setting that every model gets (so compared models share a codec), and ``model``.
Every section is built once from its merged values, so only the final config is validated.
:func:`resolve` returns the :class:`RunConfig` and the source of every value;
``nvae config ENV [--preset P]`` prints them and ``config.json`` in a run records them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, fields, replace

from .configs import CodecConfig, E2CConfig, NewtonianConfig, VAEConfig, grid_error
from .errors import UserError
from .presets import ENV_SETTINGS, PRESETS, Preset, profile, small_data
from .train.config import RunConfig, TrainConfig

__all__ = ["Resolved", "resolve", "profile_layers", "preset_names", "small_data", "parse_overrides"]

SECTIONS = ("newtonian", "e2c", "vae", "train")


def preset_names(env: str) -> list[str]:
    return [*PRESETS.get(profile(env), {}), "small-data"]


def budget_settings(preset: Preset) -> dict[str, object]:
    """What a budget preset sets in the run's config (the rest of it is data and control budget)."""
    return {"train.epochs": preset.epochs, "train.kl_start": preset.kl_start, "train.kl_end": preset.kl_end}


def profile_layers(env: str, preset: str | Preset | None, dt: float) -> list[tuple[str, dict]]:
    """The environment's and the preset's layers, in order."""
    layers = [(f"environment {env}", dict(ENV_SETTINGS.get(profile(env), {})))]
    if preset is None:
        return layers
    if isinstance(preset, Preset):
        return [*layers, ("preset", budget_settings(preset))]
    if preset == "small-data":
        return [*layers, ("preset small-data", small_data(dt))]
    if preset not in PRESETS.get(profile(env), {}):
        raise UserError(f"--preset must be one of {', '.join(preset_names(env))} for {env}, got {preset!r}")
    return [*layers, (f"preset {preset}", budget_settings(PRESETS[profile(env)][preset]))]


def parse_overrides(items: list[str]) -> dict[str, str]:
    """``["train.epochs=3", ...]`` -> ``{"train.epochs": "3"}``; a malformed item is a one-line error."""
    out = {}
    for item in items:
        if not item.isprintable():  # a line break or control character would split the one-line error
            raise UserError(f"--set {item!r}: holds a control character or line break")
        key, sep, value = item.partition("=")
        if not sep:
            raise UserError(f"--set {item}: expected SECTION.NAME=VALUE")
        out[key] = value
    return out


@dataclass(frozen=True)
class Resolved:
    config: RunConfig

    @property
    def sources(self) -> dict[str, str]:
        """``SECTION.NAME`` (and ``model``) -> the layer that set it (``default`` where none did)."""
        return self.config.sources

    def rows(self) -> list[tuple[str, object, str]]:
        """``(key, value, source)`` for every setting of the config, in section order."""
        out = [("model", self.config.model, self.sources.get("model", "default"))]
        for section in SECTIONS:
            obj = getattr(self.config, section)
            for f in fields(obj):
                key = f"{section}.{f.name}"
                out.append((key, getattr(obj, f.name), self.sources.get(key, "default")))
        return out


def _expand(key: str, value, where: str) -> dict[str, object]:
    section, _, name = key.partition(".")
    if key == "model":
        return {key: value}
    if key == "newtonian.transition":  # the model name decides it (models.build_model)
        raise UserError(
            f"{where} {key}: the transition is chosen by the model (--model newtonian, full-newtonian or "
            "fixed-newtonian), not by a setting"
        )
    if section == "codec":  # an encoder / decoder setting: every model gets it (a fair contrast)
        if name not in {f.name for f in fields(CodecConfig)}:
            codec = ", ".join(f.name for f in fields(CodecConfig))
            raise UserError(f"{where} {key}: unknown setting (codec settings: {codec})")
        return {f"{s}.{name}": value for s in SECTIONS if s != "train"}
    return {key: value}


def _convert(key: str, value, current, where: str):
    if isinstance(value, str) and not isinstance(current, str):
        try:
            if isinstance(current, bool):
                return _boolean(value)
            return type(current)(value) if current is not None else float(value)
        except ValueError:
            raise UserError(f"{where} {key}={value}: not a valid {type(current).__name__}") from None
    return value


def _boolean(text: str) -> bool:
    if str(text).lower() in ("1", "true", "yes", "on"):
        return True
    if str(text).lower() in ("0", "false", "no", "off"):
        return False
    raise ValueError(text)


def _config_error(msg: str, section: str, values: dict, sources: dict) -> UserError:
    """A dataclass's complaint, naming the flag, ``--set`` or layer that gave the value."""
    m = re.search(r"model\.(\w+)", msg)
    key = f"{section}.{m.group(1)}" if m else None
    source = sources.get(key) if key else None
    if source == "--set":
        return UserError(f"--set {key}={values[key]}: {msg}")
    set_here = [k for k in values if k.startswith(section + ".") and sources[k] == "--set"]
    msg = re.sub(r"model\.(\w+)", lambda g: "--" + g.group(1).replace("_", "-"), msg)
    if source is None and set_here:
        return UserError(f"--set {', '.join(f'{k}={values[k]}' for k in set_here)}: {msg}")
    return UserError(msg if source in (None, "flag") else f"{source}: {msg}")


def resolve(
    *,
    env: str,
    dt: float,
    action_dim: int,
    image_size: int,
    data: str,
    preset: str | Preset | None = None,
    flags: dict | None = None,
    overrides: dict | None = None,
) -> Resolved:
    """The run config of ``env`` from its layers (module docstring), with the source of each value.
    ``flags``: ``SECTION.NAME`` -> value of the flags given; ``overrides``: ``--set`` as text."""
    defaults = {"newtonian": NewtonianConfig(dt=dt), "e2c": E2CConfig(), "vae": VAEConfig(), "train": TrainConfig()}
    layers = [*profile_layers(env, preset, dt), ("flag", dict(flags or {})), ("--set", dict(overrides or {}))]
    values: dict[str, object] = {}
    sources: dict[str, str] = {}
    for source, layer in layers:
        for key, value in layer.items():
            for k, v in _expand(key, value, source).items():
                section, _, name = k.partition(".")
                if k != "model" and (section not in defaults or not hasattr(defaults[section], name)):
                    raise UserError(f"{source} {key}: unknown setting (use {'|'.join(['codec', *SECTIONS])}.NAME)")
                current = getattr(defaults[section], name) if k != "model" else "newtonian"
                values[k], sources[k] = _convert(key, v, current, source), source
    sections = {}
    for section, obj in defaults.items():
        given = {k.partition(".")[2]: v for k, v in values.items() if k.partition(".")[0] == section}
        if hasattr(obj, "broadcast_grid") and "broadcast_grid" not in given and image_size % 8 == 0:
            given["broadcast_grid"] = image_size // 8  # the decoder doubles it three times (8 at 64 px)
        try:
            sections[section] = replace(obj, **given)
        except (ValueError, UserError) as e:
            raise _config_error(str(e), section, values, sources) from None
    for section in ("newtonian", "e2c", "vae"):  # the decoder draws image_size from its grid by doublings
        c = sections[section]
        if c.decoder == "broadcast" and (error := grid_error(image_size, c.broadcast_grid)) is not None:
            raise UserError(error)
    config = RunConfig(
        data=data,
        env=env,
        dt=dt,
        action_dim=action_dim,
        image_size=image_size,
        model=str(values.get("model", "newtonian")),
        **sections,
        sources=dict(sorted(sources.items())),
    )
    return Resolved(config)
