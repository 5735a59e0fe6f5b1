from newtonian_vae.sweep import _seed


def test_the_seed_column_names_restarts_and_mirrored_axes():
    assert _seed({"seed": 3}) == "3"
    row = {
        "seed": 2,
        "restarts": [{"seed": 2, "epoch": 3, "reasons": ["x"]}, {"seed": 10002, "epoch": 3, "reasons": ["y"]}],
        "reflected": [{"seed": 20002, "epoch": 3, "axis": 0, "response": -0.02}],
    }
    assert (
        _seed(row)
        == "2 (restarted: 2 at epoch 3, 10002 at epoch 3 failed; kept 20002; axis 0 of 20002 mirrored at epoch 3)"
    )


def test_the_seed_column_names_the_starts_and_the_one_kept():
    row = {
        "seed": 5,
        "restarts": [{"seed": 5, "epoch": 3, "reasons": ["x"], "start": 0}],
        "starts": [{"start": 0, "seed": 10005, "recon_gain": 812.4}, {"start": 1, "seed": 1000005, "recon_gain": 1500}],
        "selected": 1,
    }
    assert (
        _seed(row) == "5 (restarted: 5 at epoch 3 failed; starts by recon gain: 10005 812, 1000005 1500; kept 1000005)"
    )
