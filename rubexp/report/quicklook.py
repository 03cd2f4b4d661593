"""A quick look at one raw record, as a lab engineer takes one before trusting a pipeline:
time traces of the chosen channels, the rotor orbit and its full spectrum, and a short text
summary (units, sample rate, length, levels, the strongest line of each channel).

Nothing is processed: the samples are shown in SI as the record's metadata scales them (the
only conversion), so a wrong unit or scale shows as a wrong level here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rubexp.record import CHANNELS, Record

__all__ = ["ChannelLook", "QuickLook", "quicklook", "draw_quicklook"]

_SI_UNIT = {"p": ("mm", 1e3), "a": ("m/s^2", 1.0), "g": ("V", 1.0)}


@dataclass(frozen=True)
class ChannelLook:
    """One channel's levels, in display units (mm, m/s^2, V)."""

    name: str
    stored_units: str  # the record format's unit the samples were read in (mils: um)
    unit: str
    mean: float
    rms_ac: float
    minimum: float
    maximum: float
    peak_hz: float


@dataclass(frozen=True)
class QuickLook:
    """What :func:`quicklook` found: the record's metadata and each channel's levels."""

    source: str
    sample_rate_hz: float
    duration_s: float
    n_samples: int
    stator_present: bool
    nominal_speed_hz: float | None
    channels: tuple[ChannelLook, ...]
    missing: tuple[str, ...]

    def text(self) -> str:
        """The summary as aligned lines."""
        stator = "in place" if self.stator_present else "absent"
        head = (f"{self.source}: {self.n_samples} samples at {self.sample_rate_hz:g} Hz "
                f"({self.duration_s:.3g} s), stator {stator}"
                + (f", nominal {self.nominal_speed_hz:g} Hz" if self.nominal_speed_hz else ""))
        lines = [head, f"  {'channel':8} {'read as':>7} {'mean':>11} {'ac rms':>11} "
                       f"{'min':>11} {'max':>11} {'peak Hz':>9}"]
        for c in self.channels:
            lines.append(f"  {c.name:8} {c.stored_units:>7} {c.mean:11.4g} {c.rms_ac:11.4g} "
                         f"{c.minimum:11.4g} {c.maximum:11.4g} {c.peak_hz:9.4g}  {c.unit}")
        if self.missing:
            lines.append("  not in the record: " + ", ".join(self.missing))
        return "\n".join(lines)


def _peak_hz(x: np.ndarray, fs: float) -> float:
    """The strongest line of a real signal above the first bin (Hann window)."""
    if x.size < 4:
        return float("nan")
    spec = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(x.size)))
    spec[:2] = 0.0
    return float(np.argmax(spec) * fs / x.size)


def quicklook(record: Record, channels: tuple[str, ...] | None = None) -> QuickLook:
    """Each asked channel's levels in display units (all the record holds by default)."""
    names = [c for c in (channels or CHANNELS) if record.has(c)]
    looks = []
    for c in names:
        unit, k = _SI_UNIT[c[0]]
        x = record.si(c) * k
        looks.append(ChannelLook(c, record.channels[c].units, unit, float(x.mean()),
                                 float(np.std(x)), float(x.min()), float(x.max()),
                                 _peak_hz(x, record.sample_rate_hz)))
    missing = tuple(c for c in (channels or CHANNELS) if not record.has(c))
    return QuickLook(record.source, record.sample_rate_hz, record.duration_s,
                     record.n_samples, bool(record.stator_present), record.nominal_speed_hz,
                     tuple(looks), missing)


def draw_quicklook(record: Record, out: str | Path, channels: tuple[str, ...] | None = None,
                   spin: str = "x_to_y") -> Path:
    """Time traces, the rotor orbit and its full spectrum of ``record`` as one PNG."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from rubexp.io.ingest import spin_frame
    from rubexp.report.style import RC
    from rubexp.signal.spectrum import full_spectrum

    names = [c for c in (channels or CHANNELS) if record.has(c)]
    t = record.time_s
    import matplotlib

    with matplotlib.rc_context(RC):  # type: ignore[arg-type]
        fig = Figure(figsize=(10.0, 2.0 * len(names) + 3.5), layout="constrained")
        FigureCanvasAgg(fig)
        grid = fig.add_gridspec(len(names) + 2, 2)
        for i, c in enumerate(names):
            ax = fig.add_subplot(grid[i, :])
            unit, k = _SI_UNIT[c[0]]
            ax.plot(t, record.si(c) * k, linewidth=0.5)
            ax.set_ylabel(f"{c} ({unit})")
        if names:
            ax.set_xlabel("time (s)")
        if record.has("prox_x") and record.has("prox_y"):
            z = spin_frame(record.si("prox_x"), record.si("prox_y"),
                           "y_to_x" if spin == "y_to_x" else "x_to_y") * 1e3
            orb = fig.add_subplot(grid[len(names):, 0])
            orb.plot(z.real, z.imag, linewidth=0.4)
            orb.set_aspect("equal", adjustable="datalim")
            orb.set_xlabel("x (mm)")
            orb.set_ylabel("y (mm, spin frame)")
            orb.set_title("rotor orbit")
            fs = full_spectrum(z, record.sample_rate_hz)
            sp = fig.add_subplot(grid[len(names):, 1])
            sp.plot(fs.freq_hz, fs.amplitude, linewidth=0.6)
            sp.set_xlim(-min(record.sample_rate_hz / 2, 200), min(record.sample_rate_hz / 2, 200))
            sp.set_xlabel("frequency (Hz; < 0 backward)")
            sp.set_ylabel("amplitude (mm)")
            sp.set_title("rotor full spectrum")
        fig.suptitle(Path(record.source).name)
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, format="png")
    return out
