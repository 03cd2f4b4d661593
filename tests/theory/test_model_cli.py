"""``rubexp theory RIG --model`` and the model's cache, with the simulation replaced by a
hand-made result (the simulation itself: tests/sim/test_model_transitions.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from rubexp.cli import main
from rubexp.rig import load_rig
from rubexp.theory import ModelEdge, ModelTransitions, transitions

CASE1 = load_rig("choi1994-case1")


def _fake(rig, settings=None, *, jobs=1):  # noqa: ANN001, ANN202, ARG001
    calls.append(rig.name)
    return ModelTransitions(
        rig_name=rig.name, backward_rolling_from_hz=4.2, backward_rolling_to_hz=5.9,
        backward_slipping_from_hz=5.9, backward_slipping_whirl_hz=-17.9, omega_slip_hz=9.1,
        rolling_down_to_hz=8.7, free_contact_band_hz=(9.6, 16.3),
        error_hz={"backward_rolling_from_hz": 0.02, "omega_slip_hz": 0.15,
                  "rolling_down_to_hz": 0.03, "free_contact_band_hz": [0.02, 0.02]},
        edges={"omega_slip_hz": ModelEdge(9.1, 0.15, (8.95, 9.25), "partial_rub", True)},
        settings={"step_hz": 0.5}, settle_s=4.08, top_hz=27.6, cpu_s=1.0)


calls: list[str] = []


@pytest.fixture
def fake_model(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    import rubexp.sim.model_transitions as mt
    from rubexp.report import model_cache

    monkeypatch.setattr(mt, "model_transitions", _fake)
    monkeypatch.setenv("RUBEXP_CACHE_DIR", str(tmp_path / "cache"))
    model_cache._MEMORY.clear()
    calls.clear()
    return tmp_path / "cache"


def test_model_json_has_the_transition_keys_and_their_errors(fake_model: Path) -> None:
    res = CliRunner().invoke(main, ["theory", "choi1994-case1", "--model", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    model = d.pop("model")
    assert d == json.loads(json.dumps(transitions(CASE1).to_dict()))  # the paper's, as today
    for key in d:  # the same keys as today's transitions, plus error_hz
        assert key in model, key
    assert model["criterion"] == "model" and model["omega_slip_hz"] == 9.1
    assert model["error_hz"]["omega_slip_hz"] == 0.15
    assert model["backward_slipping_to_hz"] == model["omega_slip_hz"]
    assert model["edges"]["omega_slip_hz"]["bracket_hz"] == [8.95, 9.25]
    # computed once per rig fingerprint: the second call reads the cache folder
    from rubexp.report import model_cache

    model_cache._MEMORY.clear()
    again = CliRunner().invoke(main, ["theory", "choi1994-case1", "--model", "--json"])
    assert json.loads(again.output)["model"]["cached"] is True and calls == ["choi1994-case1"]
    assert len(list((fake_model / "model").glob("*.json"))) == 1
    # another rig is another fingerprint
    CliRunner().invoke(main, ["theory", "choi1994-case2", "--model", "--json"])
    assert calls == ["choi1994-case1", "choi1994-case2"]


def test_model_table_prints_the_model_beside_the_paper(fake_model: Path) -> None:  # noqa: ARG001
    res = CliRunner().invoke(main, ["theory", "choi1994-case1", "--model"])
    assert res.exit_code == 0, res.output
    head = res.output.splitlines()[1]
    assert "paper's criteria" in head and "model (simulated)" in head
    line = next(s for s in res.output.splitlines() if s.startswith("Omega_slip"))
    assert "10.40" in line and "9.10 +- 0.15" in line and "10.60" in line
    assert "numerical error" in res.output


def test_model_key_follows_the_rig_and_not_the_report_preference() -> None:
    from rubexp.report.model_cache import model_key

    assert model_key(CASE1) != model_key(CASE1.replace(eccentricity_m=4e-4))
    assert model_key(CASE1) == model_key(load_rig("choi1994-case1"))
    assert model_key(CASE1) == model_key(CASE1.replace(report_amplitude="pp"))
