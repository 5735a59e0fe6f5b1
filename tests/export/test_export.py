"""``nvae export``: the ONNX / TorchScript encoder matches PyTorch and the standalone policy acts
as the in-package PID does."""

import json

import numpy as np
import pytest

from newtonian_vae.cli import main


def nvae(*args) -> int:
    return main([str(a) for a in args])


@pytest.mark.parametrize("fmt", ["onnx", "torchscript"])
def test_exported_policy_matches_pytorch_and_the_in_package_pid(tiny_pm_run, tmp_path, fmt, point_mass):
    from newtonian_vae.control.evaluate import OnAxes, encode_frame, latent_half_range
    from newtonian_vae.control.pid import PID, PIDGains
    from newtonian_vae.export.runtime import LatentPIDPolicy
    from newtonian_vae.train.trainer import load_model

    out = tmp_path / "policy"
    assert nvae("export", tiny_pm_run, "--out", out, "--format", fmt, "--json", tmp_path / "x.json") == 0
    check = json.loads((tmp_path / "x.json").read_text())
    assert check["max_abs_error_vs_pytorch"] <= 1e-5 and check["format"] == fmt
    model, _, state = load_model(tiny_pm_run)
    rng = np.random.default_rng(0)
    goal = point_mass.render_position(point_mass.sample_position(rng))
    frames = [point_mass.reset(rng) for _ in range(5)]
    policy = LatentPIDPolicy(out, goal_frame=goal)
    stats = state["latent_stats"]
    pid = OnAxes(PID(PIDGains(), point_mass.dt, point_mass.action_low, point_mass.action_high,
                     scale=latent_half_range(stats)[stats["axes"]]), stats["axes"], stats["signs"])  # fmt: skip
    x_goal = encode_frame(model, goal)
    for f in frames:  # a sequence, so the integral and derivative terms are exercised too
        assert np.allclose(policy(f), pid(encode_frame(model, f), x_goal), atol=1e-4)


def test_export_benchmark_reports_latency_and_refuses_to_replace_other_folders(tiny_pm_run, tmp_path, capsys):
    out, js = tmp_path / "policy", tmp_path / "bench.json"
    assert nvae("export", tiny_pm_run, "--out", out, "--benchmark", "--seconds", 0.2, "--json", js) == 0
    result = json.loads(js.read_text())
    assert {"median_ms", "p99_ms", "loop_hz", "format"} <= set(result) and result["format"] == "onnx"
    assert 0 < result["median_ms"] <= result["p99_ms"] and result["loop_hz"] > 0
    other = tmp_path / "other"
    other.mkdir()
    (other / "keep.txt").write_text("mine")
    assert nvae("export", tiny_pm_run, "--out", other) == 2
    assert "is not an exported policy folder" in capsys.readouterr().err
    assert (other / "keep.txt").read_text() == "mine"
