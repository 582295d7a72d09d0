import json

import cv2

from companion.cli_demo import run_demo


def test_demo_plans_every_available_method_and_draws(tmp_path, capsys):
    rows = run_demo(tmp_path)
    out = capsys.readouterr().out
    methods = {r["method"] for r in rows}
    assert {"zhang-suen", "astar", "maprm"} <= methods
    astar = next(r for r in rows if r["method"] == "astar")
    for r in rows:
        assert r["length_m"] >= astar["length_m"] / 1.0824 - 1e-9
        assert r["min_clearance_m"] > 0
    img = cv2.imread(str(tmp_path / "demo_plans.png"))
    assert img is not None and img.shape[1] > img.shape[0]
    assert json.loads((tmp_path / "demo_plans.json").read_text()) == json.loads(json.dumps(rows))
    assert "length m" in out
