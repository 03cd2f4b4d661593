"""Processing state as data: typed fields and structured steps decide, the text only follows.

Before, ``prepare`` decided "already low-passed" by looking for the word "lowpass" in the
provenance text, and a pipeline flag did the same, so ``"lowpass: not applied"`` read as
applied. Now ``Record.lowpass_applied_hz`` / ``lowpass_applied_order`` say it, and
``Record.provenance`` is generated from ``Record.steps``.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from rubexp._validate import RecordError, RubexpError
from rubexp.io import prepare
from rubexp.io.ingest import LOWPASS_MARGIN
from rubexp.record import CHANNELS, ProcessingStep, Record
from rubexp.rig import Rig, load_rig


def _tones(fs_hz: float, n: int = 4000) -> Record:
    t = np.arange(n) / fs_hz
    sig = np.sin(2 * np.pi * 20 * t) + np.sin(2 * np.pi * 300 * t)
    units = {"prox_x": "m", "prox_y": "m", "acc_x": "m/s^2", "acc_y": "m/s^2", "gear": "V"}
    return Record.from_arrays({c: sig.copy() for c in CHANNELS}, units, fs_hz)


@pytest.fixture(scope="module")
def rig() -> Rig:
    return load_rig("choi1994-case1")


def test_not_filtered_means_no_state_and_applied_false(rig: Rig) -> None:
    """At fs/2 <= 1.1 lowpass_hz nothing is filtered: the state says so (the old text did not)."""
    out = prepare(_tones(2 * LOWPASS_MARGIN * rig.lowpass_hz), rig)
    assert out.lowpass_applied_hz is None and out.lowpass_applied_order is None
    step = out.steps[-1]
    assert step.name == "lowpass" and step.params["applied"] is False
    assert "lowpass" in out.provenance[-1]  # the text still mentions it: nothing reads it


def test_filtered_state_and_text_generated_from_steps(rig: Rig) -> None:
    out = prepare(_tones(2000.0), rig)
    assert out.lowpass_applied_hz == rig.lowpass_hz
    assert out.lowpass_applied_order == (rig.lowpass_order or 4)
    assert out.provenance == tuple(s.text for s in out.steps)
    assert all(isinstance(p, str) for p in out.provenance)
    assert out.steps[-1].params["channels"] == ("prox_x", "prox_y", "acc_x", "acc_y")


def test_decision_reads_the_field_not_the_text(rig: Rig) -> None:
    """A step that merely mentions a low-pass does not stop the filter; the field does."""
    rec = _tones(2000.0).with_step(ProcessingStep("lowpass", {"note": "lowpass: by hand"}))
    out = prepare(rec, rig)
    assert out.lowpass_applied_hz == rig.lowpass_hz
    assert not np.array_equal(out.si("acc_x"), rec.si("acc_x"))  # really filtered
    again = prepare(out, rig)  # the field: not filtered twice
    np.testing.assert_array_equal(again.si("acc_x"), out.si("acc_x"))
    assert again.steps[-1].params["applied"] is False
    assert again.lowpass_applied_hz == out.lowpass_applied_hz


def test_already_filtered_otherwise_is_refused(rig: Rig) -> None:
    import dataclasses

    once = prepare(_tones(2000.0), rig)
    other = dataclasses.replace(rig, lowpass_hz=50.0)
    with pytest.raises(RecordError, match="already low-passed by rubexp at 100 Hz") as info:
        prepare(once, other)
    assert info.value.field == "lowpass_applied_hz" and "50 Hz" in str(info.value)


def test_state_fields_are_validated() -> None:
    rec = _tones(2000.0)
    import dataclasses

    with pytest.raises(RecordError, match="both set"):
        dataclasses.replace(rec, lowpass_applied_hz=100.0)
    with pytest.raises(RecordError, match="lowpass_applied_hz"):
        dataclasses.replace(rec, lowpass_applied_hz=-1.0, lowpass_applied_order=4)
    with pytest.raises(RecordError, match="steps"):
        dataclasses.replace(rec, steps=("lowpass: text",))
    with pytest.raises(RubexpError, match="ProcessingStep"):
        rec.with_step("lowpass: text")  # type: ignore[arg-type]


def test_processing_step_is_immutable_data() -> None:
    step = ProcessingStep("lowpass", {"cutoff_hz": np.float64(100.0), "channels": ["a", "b"],
                                      "order": np.int64(4), "applied": True, "note": None})
    assert step.params == {"cutoff_hz": 100.0, "channels": ("a", "b"), "order": 4,
                           "applied": True, "note": None}
    assert type(step.params["cutoff_hz"]) is float and type(step.params["order"]) is int
    assert str(step) == ("lowpass: cutoff_hz = 100; channels = (a, b); order = 4; "
                         "applied = True; note = None")
    assert ProcessingStep("si").text == "si"
    assert hash(step) == hash(pickle.loads(pickle.dumps(step)))
    assert step == pickle.loads(pickle.dumps(step))
    with pytest.raises(RubexpError, match="lowpass.bad"):
        ProcessingStep("lowpass", {"bad": {"nested": 1}})
    with pytest.raises(RubexpError, match="name"):
        ProcessingStep("", {})
