"""A seeded fuzz corpus of mutated records and rig files, generated at test time.

:func:`write_corpus` writes, into a folder, a run directory whose ``records/`` holds good
records of every layout beside at least 150 mutated ones, a ``baseline/`` of good
stator-free records, files outside the run that hostile records point at, and a ``rigs/``
folder of mutated rig files::

    corpus = write_corpus(tmp_path / "fuzz", seed=0)
    run = rubexp.io.read_run(corpus.run_dir)
    for m in corpus.mutants: ...          # Mutant(path, layout, mutation)

Mutations (each a named builder; offsets, positions and values drawn from ``seed``):
truncation at random offsets, random byte flips, root attributes removed / of the wrong type /
absurd (rates 0, -1, 1e12, NaN, Inf; garbage units, zero or NaN scale), channels missing, of
other lengths, 2-D, complex, string, bool, compound or null, NaN/Inf bursts, empty files, the
wrong extension, non-UTF-8 bytes, BOMs, duplicated / renamed / spaced / quoted CSV columns,
broken CSV rows and cells, nonuniform time, bogus ``[dtype]`` tables, external / virtual /
linked HDF5 storage; rig files with keys missing, of wrong types, out of range, unknown keys,
broken TOML, BOMs and non-UTF-8 bytes. Some mutants stay valid records (a BOM, spaces in the
header, a bool channel): the contract is only that reading them never raises anything but a
:class:`rubexp.RubexpError` naming the file.

Nothing is committed: every file is written here from :meth:`Record.from_arrays` records of a
few hundred samples through :func:`rubexp.io.write` (or, for files other tools write, through
h5py / scipy.io directly).
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import scipy.io
import scipy.sparse

from rubexp import io
from rubexp.record import CHANNELS, Record
from rubexp.rig import dumps_toml, load_rig, rig_to_toml

__all__ = ["Mutant", "Corpus", "write_corpus", "good_record", "LAYOUTS", "FS_HZ"]

FS_HZ = 2000.0
#: The record layouts of the corpus and their file extension.
LAYOUTS: dict[str, str] = {"hdf5": ".h5", "csv": ".csv", "mat": ".mat", "mat73": ".mat"}
UNITS = {"prox_x": "mm", "prox_y": "um", "acc_x": "g", "acc_y": "m/s^2", "gear": "V"}


@dataclass(frozen=True)
class Mutant:
    """One mutated file: the record's path (the ``.csv`` of a CSV record) or a rig file."""

    path: Path
    layout: str
    mutation: str


@dataclass(frozen=True)
class Corpus:
    """What :func:`write_corpus` wrote."""

    run_dir: Path
    good: tuple[Path, ...]
    mutants: tuple[Mutant, ...]
    rigs: tuple[Mutant, ...]
    outside: Path


def good_record(n: int = 600, *, speed_hz: float = 8.0, stator: bool = True,
                counts: bool = True, seed: int = 0) -> Record:
    """A plausible record: a forward 1X orbit of 0.1 mm, stator noise, a 60-tooth gear.

    ``counts``: int16 counts with scale/offset (as an ADC writes them), else float64 in the
    units of :data:`UNITS`.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS_HZ
    phase = 2 * np.pi * speed_hz * t
    phys = {
        "prox_x": 0.1 * np.cos(phase) + 0.002 * rng.standard_normal(n),  # mm
        "prox_y": 100.0 * np.sin(phase) + 2.0 * rng.standard_normal(n),  # um
        "acc_x": 0.05 * rng.standard_normal(n),  # g
        "acc_y": 0.5 * rng.standard_normal(n),  # m/s^2
        "gear": np.where(np.sin(60 * phase) > 0, 4.0, 0.5),  # V
    }
    names = CHANNELS if stator else ("prox_x", "prox_y", "gear")
    if not counts:
        return Record.from_arrays({c: phys[c] for c in names}, {c: UNITS[c] for c in names},
                                  FS_HZ, stator_present=stator, nominal_speed_hz=speed_hz,
                                  start_time="2024-05-01T12:00:00",
                                  extra={"sweep_direction": "up"})
    scale = {"prox_x": 1e-4, "prox_y": 0.05, "acc_x": 1e-4, "acc_y": 1e-3, "gear": 2e-3}
    offset = {"prox_x": 0.0, "prox_y": 0.0, "acc_x": 0.0, "acc_y": 0.0, "gear": 2.0}
    chans = {c: np.round((phys[c] - offset[c]) / scale[c]).astype(np.int16) for c in names}
    return Record.from_arrays(chans, {c: UNITS[c] for c in names}, FS_HZ,
                              stator_present=stator, scale={c: scale[c] for c in names},
                              offset={c: offset[c] for c in names}, nominal_speed_hz=speed_hz,
                              extra={"sweep_direction": "up"})


# --- helpers -------------------------------------------------------------------------------
def _with(rec: Record, **chans: np.ndarray) -> Record:
    """``rec`` with some stored channels replaced (same units/scale/offset)."""
    arrays = {c: rec.raw(c) for c in rec.channels}
    arrays.update(chans)
    return Record.from_arrays(arrays, {c: i.units for c, i in rec.channels.items()},
                              rec.sample_rate_hz, stator_present=rec.stator_present,
                              scale={c: i.scale for c, i in rec.channels.items()},
                              offset={c: i.offset for c, i in rec.channels.items()},
                              nominal_speed_hz=rec.nominal_speed_hz)


def _burst(rec: Record, rng: np.random.Generator, value: float) -> Record:
    name = str(rng.choice(list(rec.channels)))
    x = rec.raw(name).astype(np.float64)
    i = int(rng.integers(0, rec.n_samples - 20))
    x[i:i + int(rng.integers(1, 20))] = value
    return _with(rec, **{name: x})


def _truncate(path: Path, rng: np.random.Generator) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(rng.integers(1, len(data)))])


def _flip(path: Path, rng: np.random.Generator, n_flips: int) -> None:
    data = bytearray(path.read_bytes())
    for i in rng.integers(0, len(data), n_flips):
        data[int(i)] ^= 1 << int(rng.integers(0, 8))
    path.write_bytes(bytes(data))


def _h5_edit(path: Path, edit: Callable[[h5py.File], Any]) -> None:
    with h5py.File(path, "r+") as f:
        edit(f)


def _replace_ds(group: h5py.Group, name: str, data: Any, units: Any = "keep") -> None:
    attrs = dict(group[name].attrs) if name in group else {}
    if name in group:
        del group[name]
    ds = group.create_dataset(name, data=data)
    for k, v in attrs.items():
        ds.attrs[k] = v
    if units != "keep":
        ds.attrs["units"] = units


#: Absurd or mistyped values of a root attribute (sample rate first).
_ABSURD_RATES: tuple[Any, ...] = (0.0, -1.0, 1e12, float("nan"), float("inf"), 1e-9, "fast")
_GARBAGE_UNITS: tuple[Any, ...] = ("furlong", "", "MM", 42, "m/s")


# --- HDF5 ----------------------------------------------------------------------------------
def _hdf5_mutations(outside: Path) -> dict[str, Callable[[Path, np.random.Generator], None]]:
    """HDF5 mutations: each edits a freshly written good record in place."""

    def attr(key: str, value: Any) -> Callable[[Path, np.random.Generator], None]:
        return lambda p, rng: _h5_edit(p, lambda f: f.attrs.__setitem__(key, value))

    def delattr_(key: str) -> Callable[[Path, np.random.Generator], None]:
        return lambda p, rng: _h5_edit(p, lambda f: f.attrs.__delitem__(key))

    def chattr(key: str, value: Any) -> Callable[[Path, np.random.Generator], None]:
        def run(p: Path, rng: np.random.Generator) -> None:
            name = str(rng.choice(CHANNELS))
            _h5_edit(p, lambda f: f[f"channels/{name}"].attrs.__setitem__(key, value))
        return run

    def channel(make: Callable[[int, np.random.Generator], Any], name: str | None = None
                ) -> Callable[[Path, np.random.Generator], None]:
        def run(p: Path, rng: np.random.Generator) -> None:
            ch = name or str(rng.choice(CHANNELS))
            _h5_edit(p, lambda f: _replace_ds(f["channels"], ch, make(int(
                f["channels/prox_x"].shape[0]), rng)))
        return run

    def external_ds(p: Path, rng: np.random.Generator) -> None:
        raw = outside / f"{p.stem}.bin"

        def edit(f: h5py.File) -> None:
            n = int(f["channels/prox_x"].shape[0])
            raw.write_bytes(np.zeros(n).tobytes())  # a file the record must not read
            attrs = dict(f["channels/prox_x"].attrs)
            del f["channels/prox_x"]
            ds = f["channels"].create_dataset("prox_x", shape=(n,), dtype="f8",
                                              external=[(str(raw), 0, h5py.h5f.UNLIMITED)])
            ds.attrs.update(attrs)
        _h5_edit(p, edit)

    def other_file(p: Path) -> Path:
        with h5py.File(p, "r") as f:
            n = int(f["channels/prox_x"].shape[0])
        target = outside / f"{p.stem}.target.h5"
        io.write(good_record(n, seed=99), target)
        return target

    def virtual_ds(p: Path, rng: np.random.Generator) -> None:
        target = other_file(p)
        with h5py.File(target, "r") as f:
            n = int(f["channels/prox_x"].shape[0])
        layout = h5py.VirtualLayout(shape=(n,), dtype="i2")
        layout[:] = h5py.VirtualSource(str(target), "channels/prox_x", shape=(n,))

        def edit(f: h5py.File) -> None:
            attrs = dict(f["channels/prox_x"].attrs)
            del f["channels/prox_x"]
            f["channels"].create_virtual_dataset("prox_x", layout)
            f["channels/prox_x"].attrs.update(attrs)
        _h5_edit(p, edit)

    def external_link(p: Path, rng: np.random.Generator) -> None:
        target = other_file(p)
        name = str(rng.choice(CHANNELS))

        def edit(f: h5py.File) -> None:
            del f[f"channels/{name}"]
            f[f"channels/{name}"] = h5py.ExternalLink(str(target), f"channels/{name}")
        _h5_edit(p, edit)

    def channels_external(p: Path, rng: np.random.Generator) -> None:
        target = other_file(p)

        def edit(f: h5py.File) -> None:
            del f["channels"]
            f["channels"] = h5py.ExternalLink(str(target), "channels")
        _h5_edit(p, edit)

    def soft_link(p: Path, rng: np.random.Generator) -> None:
        def edit(f: h5py.File) -> None:
            f.move("channels/gear", "gear_elsewhere")
            f["channels/gear"] = h5py.SoftLink("/gear_elsewhere")
        _h5_edit(p, edit)

    def channels_soft(p: Path, rng: np.random.Generator) -> None:
        def edit(f: h5py.File) -> None:
            f.move("channels", "data")
            f["channels"] = h5py.SoftLink("/data")
        _h5_edit(p, edit)

    def rng_floats(n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.standard_normal(n)

    muts: dict[str, Callable[[Path, np.random.Generator], None]] = {
        "external_dataset": external_ds,
        "virtual_dataset": virtual_ds,
        "external_link_channel": external_link,
        "external_link_channels": channels_external,
        "soft_link_channel": soft_link,
        "soft_link_channels": channels_soft,
        "channels_is_dataset": lambda p, rng: _h5_edit(p, lambda f: (
            f.__delitem__("channels"), f.create_dataset("channels", data=np.zeros(3)))),
        "channel_is_group": lambda p, rng: _h5_edit(p, lambda f: (
            f.__delitem__("channels/acc_y"), f.create_group("channels/acc_y"))),
        "channel_is_named_datatype": lambda p, rng: _h5_edit(p, lambda f: (
            f.__delitem__("channels/acc_x"), f["channels"].__setitem__("acc_x",
                                                                       np.dtype("f8")))),
        "no_channels": lambda p, rng: _h5_edit(p, lambda f: f.__delitem__("channels")),
        "unknown_channel": lambda p, rng: _h5_edit(p, lambda f: f["channels"].create_dataset(
            "prox_z", data=np.zeros(600))),
        "channel_other_length": channel(lambda n, rng: rng.standard_normal(
            n - int(rng.integers(1, n)))),
        "channel_longer": channel(lambda n, rng: rng.standard_normal(n + 7)),
        "channel_2d": channel(lambda n, rng: rng.standard_normal((n, 2))),
        "channel_2d_row": channel(lambda n, rng: rng.standard_normal((1, n))),
        "channel_complex": channel(lambda n, rng: rng.standard_normal(n) * (1 + 1j)),
        "channel_string": channel(lambda n, rng: np.array(["x"] * n, dtype="S1")),
        "channel_vlen_string": channel(lambda n, rng: np.array(
            ["ab"] * n, dtype=h5py.string_dtype())),
        "channel_bool": channel(lambda n, rng: rng.standard_normal(n) > 0),
        "channel_compound": channel(lambda n, rng: np.zeros(n, dtype=[("a", "f8"),
                                                                      ("b", "i4")])),
        "channel_null": channel(lambda n, rng: h5py.Empty("f8")),
        "channel_scalar": channel(lambda n, rng: 3.0),
        "channel_empty": channel(lambda n, rng: np.zeros(0)),
        "channel_int64_huge": channel(lambda n, rng: np.full(n, 2 ** 62, dtype=np.int64)),
        "channel_float16": channel(lambda n, rng: rng.standard_normal(n).astype(np.float16)),
        "channel_random_floats": channel(rng_floats),
    }
    for ch in ("prox_x", "gear", "acc_y"):
        muts[f"missing_{ch}"] = (lambda c: lambda p, rng: _h5_edit(
            p, lambda f: f.__delitem__(f"channels/{c}")))(ch)
    for key in ("sample_rate_hz", "stator_present", "rubexp_format", "format_version"):
        muts[f"no_attr_{key}"] = delattr_(key)
    for i, v in enumerate(_ABSURD_RATES):
        muts[f"rate_{i}_{v!r}"] = attr("sample_rate_hz", v)
    muts["rate_array"] = attr("sample_rate_hz", np.array([2000.0, 2000.0]))
    muts["rate_bytes"] = attr("sample_rate_hz", np.bytes_(b"\xff\xfe2000"))
    muts["stator_maybe"] = attr("stator_present", "maybe")
    muts["stator_2"] = attr("stator_present", 2)
    muts["speed_negative"] = attr("nominal_speed_hz", -5.0)
    muts["speed_nan"] = attr("nominal_speed_hz", float("nan"))
    muts["start_time_garbage"] = attr("start_time", "yesterday")
    muts["start_time_number"] = attr("start_time", 12.5)
    muts["description_array"] = attr("description", np.arange(3))
    muts["format_version_99"] = attr("format_version", 99)
    muts["rubexp_format_results"] = attr("rubexp_format", "results")
    for i, u in enumerate(_GARBAGE_UNITS):
        muts[f"units_{i}_{u!r}"] = chattr("units", u)
    muts["units_non_utf8"] = chattr("units", np.bytes_(b"\xff\xfemm"))
    muts["units_removed"] = lambda p, rng: _h5_edit(
        p, lambda f: f["channels/prox_y"].attrs.__delitem__("units"))
    muts["scale_zero"] = chattr("scale", 0.0)
    muts["scale_nan"] = chattr("scale", float("nan"))
    muts["scale_huge"] = chattr("scale", 1e308)
    muts["scale_string"] = chattr("scale", "big")
    muts["offset_inf"] = chattr("offset", float("inf"))
    return muts


# --- CSV + TOML ----------------------------------------------------------------------------
def _csv_lines(path: Path) -> list[str]:
    return path.read_text(encoding="utf-8").splitlines()


def _csv_write(path: Path, lines: list[str]) -> None:
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _toml_edit(path: Path, edit: Callable[[dict[str, Any]], None]) -> None:
    side = path.with_suffix(".toml")
    meta = tomllib.loads(side.read_text(encoding="utf-8"))
    edit(meta)
    side.write_text(dumps_toml(meta), encoding="utf-8")


def _csv_mutations() -> dict[str, Callable[[Path, np.random.Generator], None]]:
    def lines(edit: Callable[[list[str], np.random.Generator], list[str]]
              ) -> Callable[[Path, np.random.Generator], None]:
        return lambda p, rng: _csv_write(p, edit(_csv_lines(p), rng))

    def header(new: str) -> Callable[[Path, np.random.Generator], None]:
        return lines(lambda ls, rng: [new] + ls[1:])

    def toml(edit: Callable[[dict[str, Any]], None]) -> Callable[[Path, np.random.Generator],
                                                                  None]:
        return lambda p, rng: _toml_edit(p, edit)

    def toml_text(edit: Callable[[str], str]) -> Callable[[Path, np.random.Generator], None]:
        def run(p: Path, rng: np.random.Generator) -> None:
            side = p.with_suffix(".toml")
            side.write_text(edit(side.read_text(encoding="utf-8")), encoding="utf-8")
        return run

    def cell(value: str, n_cells: int = 1) -> Callable[[Path, np.random.Generator], None]:
        def edit(ls: list[str], rng: np.random.Generator) -> list[str]:
            for _ in range(n_cells):
                row = int(rng.integers(1, len(ls)))
                cells = ls[row].split(",")
                cells[int(rng.integers(1, len(cells)))] = value
                ls[row] = ",".join(cells)
            return ls
        return lines(edit)

    def set_time(make: Callable[[int, np.random.Generator], np.ndarray]
                 ) -> Callable[[Path, np.random.Generator], None]:
        def edit(ls: list[str], rng: np.random.Generator) -> list[str]:
            t = make(len(ls) - 1, rng)
            return [ls[0]] + [f"{float(t[i])!r}," + row.split(",", 1)[1]
                              for i, row in enumerate(ls[1:])]
        return lines(edit)

    def sidecar_bytes(edit: Callable[[bytes], bytes]) -> Callable[[Path, np.random.Generator],
                                                                  None]:
        def run(p: Path, rng: np.random.Generator) -> None:
            side = p.with_suffix(".toml")
            side.write_bytes(edit(side.read_bytes()))
        return run

    def csv_bytes(edit: Callable[[bytes, np.random.Generator], bytes]
                  ) -> Callable[[Path, np.random.Generator], None]:
        return lambda p, rng: p.write_bytes(edit(p.read_bytes(), rng))

    def insert_bytes(data: bytes, rng: np.random.Generator) -> bytes:
        i = int(rng.integers(0, len(data)))
        return data[:i] + b"\xff\xfe\xc3" + data[i:]

    def uniform(n: int, rng: np.random.Generator) -> np.ndarray:
        return np.arange(n) / FS_HZ

    cols = "time_s,prox_x,prox_y,acc_x,acc_y,gear"
    muts: dict[str, Callable[[Path, np.random.Generator], None]] = {
        "header_only": lines(lambda ls, rng: ls[:1]),
        "header_and_one_row": lines(lambda ls, rng: ls[:2]),
        "no_header": lines(lambda ls, rng: ls[1:]),
        "header_spaces": header(", ".join(cols.split(","))),
        "header_spaces_around": header(" , ".join(cols.split(",")) + " "),
        "header_quoted": header(",".join(f'"{c}"' for c in cols.split(","))),
        "header_bom": csv_bytes(lambda b, rng: b"\xef\xbb\xbf" + b),
        "header_duplicated": header("time_s,prox_x,prox_x,acc_x,acc_y,gear"),
        "header_renamed": header("time_s,prox_X,prox_y,acc_x,acc_y,gear"),
        "header_unknown_extra": lines(lambda ls, rng: [ls[0] + ",temperature_c"]
                                      + [r + ",21.5" for r in ls[1:]]),
        "header_missing_gear": lines(lambda ls, rng: [",".join(r.split(",")[:-1])
                                                      for r in ls]),
        "header_time_renamed": header("t,prox_x,prox_y,acc_x,acc_y,gear"),
        "row_short": lines(lambda ls, rng: ls[:5] + [",".join(ls[5].split(",")[:3])]
                           + ls[6:]),
        "row_long": lines(lambda ls, rng: ls[:5] + [ls[5] + ",1,2"] + ls[6:]),
        "cell_string": cell("oops"),
        "cell_empty": cell(""),
        "cell_nan_burst": cell("nan", 12),
        "cell_inf": cell("inf", 3),
        "cell_huge": cell("1e400"),
        "cell_hex": cell("0x1F"),
        "non_utf8_csv": csv_bytes(insert_bytes),
        "nul_bytes_csv": csv_bytes(lambda b, rng: b[:40] + b"\x00\x00" + b[40:]),
        "time_jitter": set_time(lambda n, rng: np.arange(n) / FS_HZ
                                + rng.uniform(-0.45, 0.45, n) / FS_HZ),
        "time_dropped_row": lines(lambda ls, rng: ls[:100] + ls[101:]),
        "time_backwards": lines(lambda ls, rng: ls[:50] + [ls[51], ls[50]] + ls[52:]),
        "time_constant": set_time(lambda n, rng: np.zeros(n)),
        "time_nan": set_time(lambda n, rng: np.where(np.arange(n) == 7, np.nan,
                                                     np.arange(n) / FS_HZ)),
        "time_rate_mismatch": set_time(lambda n, rng: np.arange(n) / (FS_HZ * 1.01)),
        "time_few_decimals": set_time(lambda n, rng: np.round(uniform(n, rng), 4)),
        "sidecar_missing": lambda p, rng: p.with_suffix(".toml").unlink(),
        "sidecar_empty": sidecar_bytes(lambda b: b""),
        "sidecar_broken": toml_text(lambda s: s.replace("=", "= =", 1)),
        "sidecar_bom": sidecar_bytes(lambda b: b"\xef\xbb\xbf" + b),
        "sidecar_non_utf8": sidecar_bytes(lambda b: b.replace(b"up", b"\xff\xfe", 1)),
        "dtype_not_table": toml(lambda m: m.__setitem__("dtype", 3)),
        "dtype_number": toml(lambda m: m["dtype"].__setitem__("prox_x", 7)),
        "dtype_unknown": toml(lambda m: m["dtype"].__setitem__("prox_x", "float99")),
        "dtype_complex": toml(lambda m: m["dtype"].__setitem__("acc_x", "complex128")),
        "dtype_string": toml(lambda m: m["dtype"].__setitem__("gear", "str")),
        "dtype_object": toml(lambda m: m["dtype"].__setitem__("gear", "O")),
        "dtype_table_value": toml(lambda m: m["dtype"].__setitem__("gear", [1, 2])),
        "dtype_int8_overflow": toml(lambda m: m["dtype"].__setitem__("prox_y", "int8")),
        "dtype_unknown_channel": toml(lambda m: m["dtype"].__setitem__("prox_z", "int16")),
        "units_missing": toml(lambda m: m.__delitem__("units")),
        "units_not_table": toml(lambda m: m.__setitem__("units", "mm")),
        "units_garbage": toml(lambda m: m["units"].__setitem__("acc_x", "furlong")),
        "units_number": toml(lambda m: m["units"].__setitem__("gear", 5)),
        "units_channel_missing": toml(lambda m: m["units"].__delitem__("prox_y")),
        "scale_zero": toml(lambda m: m["scale"].__setitem__("prox_x", 0.0)),
        "scale_nan": toml(lambda m: m["scale"].__setitem__("prox_x", float("nan"))),
        "scale_string": toml(lambda m: m["scale"].__setitem__("prox_x", "x")),
        "offset_inf": toml(lambda m: m["offset"].__setitem__("gear", float("inf"))),
        "stator_string": toml(lambda m: m.__setitem__("stator_present", "yes")),
        "stator_missing": toml(lambda m: m.__delitem__("stator_present")),
        "speed_table": toml_text(lambda s: s + "\n[nominal_speed_hz]\na = 1\n"),
        "start_time_datetime": toml_text(lambda s: s.replace(
            'sweep_direction = "up"', 'sweep_direction = "up"\nstart_time = 2024-05-01T12:00:00')),
        "unknown_keys": toml(lambda m: m.update(operator="ann", extra_table={"a": 1})),
        "rate_missing": toml(lambda m: m.__delitem__("sample_rate_hz")),
    }
    for i, v in enumerate(_ABSURD_RATES):
        muts[f"rate_{i}_{v!r}"] = toml((lambda val: lambda m: m.__setitem__(
            "sample_rate_hz", val))(v))
    return muts


# --- MAT v5 (as other tools write it) --------------------------------------------------------
def _mat_vars(rec: Record) -> dict[str, Any]:
    out: dict[str, Any] = {c: rec.raw(c).reshape(-1, 1) for c in rec.channels}
    out.update(sample_rate_hz=rec.sample_rate_hz, stator_present=rec.stator_present,
               nominal_speed_hz=rec.nominal_speed_hz or 0.0,
               units={c: i.units for c, i in rec.channels.items()},
               scale={c: i.scale for c, i in rec.channels.items()},
               offset={c: i.offset for c, i in rec.channels.items()})
    return out


def _mat_mutations() -> dict[str, Callable[[dict[str, Any], int, np.random.Generator], None]]:
    def chan(make: Callable[[int, np.random.Generator], Any], name: str | None = None
             ) -> Callable[[dict[str, Any], int, np.random.Generator], None]:
        def run(v: dict[str, Any], n: int, rng: np.random.Generator) -> None:
            v[name or str(rng.choice(CHANNELS))] = make(n, rng)
        return run

    def setv(key: str, value: Any) -> Callable[[dict[str, Any], int, np.random.Generator],
                                               None]:
        return lambda v, n, rng: v.__setitem__(key, value)

    muts: dict[str, Callable[[dict[str, Any], int, np.random.Generator], None]] = {
        "missing_gear": lambda v, n, rng: v.pop("gear"),
        "missing_acc_x": lambda v, n, rng: v.pop("acc_x"),
        "missing_rate": lambda v, n, rng: v.pop("sample_rate_hz"),
        "missing_stator": lambda v, n, rng: v.pop("stator_present"),
        "missing_units": lambda v, n, rng: v.pop("units"),
        "units_field_missing": lambda v, n, rng: v["units"].pop("prox_x"),
        "units_garbage": lambda v, n, rng: v["units"].__setitem__("prox_y", "furlong"),
        "units_number": lambda v, n, rng: v["units"].__setitem__("gear", 3.0),
        "units_char_vars": lambda v, n, rng: (v.pop("units"), v.update(
            {f"units_{c}": UNITS[c] for c in CHANNELS})),
        "units_cell": lambda v, n, rng: v.__setitem__("units", np.array(
            ["mm", "um"], dtype=object)),
        "rate_string": setv("sample_rate_hz", "2000"),
        "rate_array": setv("sample_rate_hz", np.array([2000.0, 1000.0])),
        "rate_big_array": setv("sample_rate_hz", np.zeros(5000)),
        "stator_string": setv("stator_present", "yes"),
        "stator_struct": setv("stator_present", {"a": 1.0}),
        "speed_string": setv("nominal_speed_hz", "fast"),
        "start_time_number": setv("start_time", 3.0),
        "scale_zero": lambda v, n, rng: v["scale"].__setitem__("acc_y", 0.0),
        "scale_nan": lambda v, n, rng: v["scale"].__setitem__("acc_y", float("nan")),
        "channel_2d": chan(lambda n, rng: rng.standard_normal((n, 2))),
        "channel_3d": chan(lambda n, rng: rng.standard_normal((n, 1, 2))),
        "channel_complex": chan(lambda n, rng: rng.standard_normal((n, 1)) * (1 + 2j)),
        "channel_char": chan(lambda n, rng: "x" * n),
        "channel_logical": chan(lambda n, rng: (rng.standard_normal((n, 1)) > 0)),
        "channel_cell": chan(lambda n, rng: np.array([[1.0, 2.0], "a"], dtype=object)),
        "channel_struct": chan(lambda n, rng: {"data": np.zeros(n)}),
        "channel_sparse": chan(lambda n, rng: scipy.sparse.csc_matrix(np.eye(3))),
        "channel_other_length": chan(lambda n, rng: rng.standard_normal((n - 11, 1))),
        "channel_empty": chan(lambda n, rng: np.zeros((0, 0))),
        "channel_int8": chan(lambda n, rng: rng.integers(-100, 100, (n, 1)).astype(np.int8)),
        "channel_uint64": chan(lambda n, rng: np.full((n, 1), 2 ** 63, dtype=np.uint64)),
        "channel_single_row": chan(lambda n, rng: rng.standard_normal((1, n))),
    }
    for i, rate in enumerate(_ABSURD_RATES[:-1]):
        muts[f"rate_{i}_{rate!r}"] = setv("sample_rate_hz", rate)
    return muts


# --- MAT v7.3 (HDF5 behind a MATLAB header) ---------------------------------------------------
def _mat73_mutations(outside: Path) -> dict[str, Callable[[Path, np.random.Generator], None]]:
    def edit(fn: Callable[[h5py.File, np.random.Generator], Any]
             ) -> Callable[[Path, np.random.Generator], None]:
        return lambda p, rng: _h5_edit(p, lambda f: fn(f, rng))

    def replace(name: str | None, make: Callable[[int, np.random.Generator], Any],
                cls: str = "double") -> Callable[[Path, np.random.Generator], None]:
        def fn(f: h5py.File, rng: np.random.Generator) -> None:
            ch = name or str(rng.choice(CHANNELS))
            n = int(f["prox_x"].shape[1])
            del f[ch]
            ds = f.create_dataset(ch, data=make(n, rng))
            ds.attrs["MATLAB_class"] = np.bytes_(cls)
        return edit(fn)

    def ext_link(p: Path, rng: np.random.Generator) -> None:
        target = outside / f"{p.stem}.target.mat"
        with h5py.File(p, "r") as f:
            n = int(f["prox_x"].shape[1])
        io.write(good_record(n, seed=98), target, format="mat73")
        name = str(rng.choice(CHANNELS))

        def fn(f: h5py.File) -> None:
            del f[name]
            f[name] = h5py.ExternalLink(str(target), name)
        _h5_edit(p, fn)

    def ext_ds(p: Path, rng: np.random.Generator) -> None:
        raw = outside / f"{p.stem}.bin"

        def fn(f: h5py.File) -> None:
            n = int(f["gear"].shape[1])
            raw.write_bytes(np.zeros(n).tobytes())
            del f["gear"]
            ds = f.create_dataset("gear", shape=(1, n), dtype="f8",
                                  external=[(str(raw), 0, h5py.h5f.UNLIMITED)])
            ds.attrs["MATLAB_class"] = np.bytes_("double")
        _h5_edit(p, fn)

    def soft(p: Path, rng: np.random.Generator) -> None:
        def fn(f: h5py.File) -> None:
            f.move("sample_rate_hz", "rate_elsewhere")
            f["sample_rate_hz"] = h5py.SoftLink("/rate_elsewhere")
        _h5_edit(p, fn)

    return {
        "external_link": ext_link,
        "external_dataset": ext_ds,
        "soft_link": soft,
        "missing_gear": edit(lambda f, rng: f.__delitem__("gear")),
        "missing_rate": edit(lambda f, rng: f.__delitem__("sample_rate_hz")),
        "missing_units": edit(lambda f, rng: f.__delitem__("units_prox_x")),
        "class_garbage": edit(lambda f, rng: f["acc_x"].attrs.__setitem__(
            "MATLAB_class", np.bytes_(b"\xff\xfe"))),
        "class_number": edit(lambda f, rng: f["acc_x"].attrs.__setitem__("MATLAB_class", 7)),
        "class_removed": edit(lambda f, rng: f["acc_x"].attrs.__delitem__("MATLAB_class")),
        "empty_flag_array": edit(lambda f, rng: f["units_gear"].attrs.__setitem__(
            "MATLAB_empty", np.array([1, 0]))),
        "char_codes_invalid": replace("units_gear", lambda n, rng: np.array(
            [[-5.5], [1e12]]), "char"),
        "rate_char": replace("sample_rate_hz", lambda n, rng: np.array(
            [[ord(c)] for c in "2000"], dtype=np.uint16), "char"),
        "rate_nan": replace("sample_rate_hz", lambda n, rng: np.array([[np.nan]])),
        "rate_1e12": replace("sample_rate_hz", lambda n, rng: np.array([[1e12]])),
        "channel_2d": replace(None, lambda n, rng: rng.standard_normal((3, n))),
        "channel_complex": replace(None, lambda n, rng: np.zeros(
            (1, n), dtype=[("real", "f8"), ("imag", "f8")])),
        "channel_char": replace(None, lambda n, rng: np.full((1, n), 65, np.uint16), "char"),
        "channel_struct": edit(lambda f, rng: (f.__delitem__("prox_y"),
                                               f.create_group("prox_y"))),
        "named_datatype": edit(lambda f, rng: (f.__delitem__("gear"),
                                               f.__setitem__("gear", np.dtype("f8")))),
        "metadata_named_datatype": edit(lambda f, rng: (
            f.__delitem__("nominal_speed_hz"), f.__setitem__("nominal_speed_hz",
                                                             np.dtype("f8")))),
        "channel_other_length": replace(None, lambda n, rng: rng.standard_normal((1, n - 3))),
        "channel_nan_burst": replace("acc_y", lambda n, rng: np.where(
            np.arange(n) % 50 == 0, np.nan, 0.0).reshape(1, n)),
        "units_struct_group": edit(lambda f, rng: (f.__delitem__("units_prox_y"),
                                                   f.create_group("units_prox_y"))),
    }


# --- rig files -----------------------------------------------------------------------------
def _rig_mutations() -> dict[str, Callable[[str, np.random.Generator], bytes]]:
    base = tomllib.loads(rig_to_toml(load_rig("choi1994-case1")))

    def tables(edit: Callable[[dict[str, Any]], None]) -> Callable[[str, np.random.Generator],
                                                                   bytes]:
        def run(text: str, rng: np.random.Generator) -> bytes:
            data = tomllib.loads(text)
            edit(data)
            return dumps_toml(data).encode()
        return run

    def setkey(table: str | None, key: str, value: Any) -> Callable[[str, np.random.Generator],
                                                                    bytes]:
        def edit(d: dict[str, Any]) -> None:
            (d if table is None else d[table])[key] = value
        return tables(edit)

    def delkey(table: str | None, key: str) -> Callable[[str, np.random.Generator], bytes]:
        def edit(d: dict[str, Any]) -> None:
            del (d if table is None else d[table])[key]
        return tables(edit)

    muts: dict[str, Callable[[str, np.random.Generator], bytes]] = {
        "empty": lambda text, rng: b"",
        "truncated": lambda text, rng: text.encode()[: int(rng.integers(1, len(text)))],
        "broken_bracket": lambda text, rng: text.replace("[rotor]", "[rotor").encode(),
        "broken_equals": lambda text, rng: text.replace("=", "==", 1).encode(),
        "duplicate_key": lambda text, rng: text.replace("[rotor]", "[rotor]\nmass_kg = 1.0",
                                                        1).encode(),
        "bom": lambda text, rng: b"\xef\xbb\xbf" + text.encode(),
        "non_utf8": lambda text, rng: text.encode().replace(b"choi", b"\xff\xfe", 1),
        "binary": lambda text, rng: bytes(rng.integers(0, 256, 300, dtype=np.uint8)),
        "unknown_top_key": setkey(None, "colour", "red"),
        "unknown_table": setkey(None, "motor", {"power_w": 100.0}),
        "unknown_key_in_table": setkey("rotor", "mass_lb", 1.0),
        "table_is_value": setkey(None, "rotor", 3.0),
        "spin_sideways": setkey("acquisition", "spin", "sideways"),
        "spin_number": setkey("acquisition", "spin", 1),
        "lowpass_order_1000": setkey("acquisition", "lowpass_order", 1000),
        "lowpass_order_zero": setkey("acquisition", "lowpass_order", 0),
        "lowpass_order_float": setkey("acquisition", "lowpass_order", 2.5),
        "teeth_float": setkey("gear", "teeth", 59.5),
        "teeth_zero": setkey("gear", "teeth", 0),
        "name_number": setkey(None, "name", 5),
    }
    for table, keys in base.items():
        if not isinstance(keys, dict):
            muts[f"missing_{table}"] = delkey(None, table)
            continue
        for key in keys:
            muts[f"missing_{table}.{key}"] = delkey(table, key)
            for label, value in (("string", "abc"), ("negative", -1.0), ("zero", 0.0),
                                 ("nan", float("nan")), ("inf", float("inf")),
                                 ("huge", 1e300), ("array", [1.0, 2.0]), ("bool", True)):
                muts[f"{table}.{key}={label}"] = setkey(table, key, value)
    return muts


# --- the corpus ----------------------------------------------------------------------------
def _write_good(path: Path, layout: str, rec: Record) -> Path:
    return io.write(rec, path, format="mat73" if layout == "mat73" else None)


def write_corpus(folder: Path, seed: int = 0, *, n_samples: int = 600) -> Corpus:
    """Write the corpus into ``folder`` (created; must not hold a previous corpus).

    Parameters
    ----------
    folder : Path
        Gets ``run/`` (``rig.toml``, ``records/`` with the good and mutated records,
        ``baseline/`` with good stator-free records), ``outside/`` (files that hostile records
        link to, outside the run) and ``rigs/`` (mutated rig files).
    seed : int
        Seeds every random choice (offsets, flipped bits, channels, values).
    n_samples : int
        Samples per good record (mutations keep or change it).

    Returns
    -------
    Corpus
    """
    rng = np.random.default_rng(seed)
    run_dir = folder / "run"
    rec_dir, base_dir, outside, rig_dir = (run_dir / "records", run_dir / "baseline",
                                           folder / "outside", folder / "rigs")
    for d in (rec_dir, base_dir, outside, rig_dir):
        d.mkdir(parents=True)
    rig_text = rig_to_toml(load_rig("choi1994-case1"))
    (run_dir / "rig.toml").write_text(rig_text, encoding="utf-8")

    good: list[Path] = []
    for k, (layout, ext) in enumerate(LAYOUTS.items()):
        for j, counts in enumerate((True, False)):
            rec = good_record(n_samples, speed_hz=6.0 + 2 * k + j, counts=counts, seed=k)
            good.append(_write_good(rec_dir / f"good_{layout}_{j}{ext}", layout, rec))
        base = good_record(n_samples, speed_hz=6.0 + 3 * k, stator=False, seed=10 + k)
        good.append(_write_good(base_dir / f"base_{layout}{ext}", layout, base))

    mutants: list[Mutant] = []

    def fresh(layout: str, name: str, rec: Record | None = None) -> Path:
        stem = f"{layout}_{len(mutants):03d}_{name}"
        stem = "".join(c if c.isalnum() or c in "_-" else "_" for c in stem)
        return _write_good(rec_dir / (stem + LAYOUTS[layout]), layout,
                           rec if rec is not None else good_record(
                               n_samples, seed=int(rng.integers(1000))))

    for name, mut in _hdf5_mutations(outside).items():
        p = fresh("hdf5", name)
        mut(p, rng)
        mutants.append(Mutant(p, "hdf5", name))
    for name, csv_mut in _csv_mutations().items():
        p = fresh("csv", name)
        csv_mut(p, rng)
        mutants.append(Mutant(p, "csv", name))
    for name, mat_mut in _mat_mutations().items():
        stem = f"mat_{len(mutants):03d}_{name}"
        p = rec_dir / ("".join(c if c.isalnum() or c in "_-" else "_" for c in stem) + ".mat")
        variables = _mat_vars(good_record(n_samples, seed=int(rng.integers(1000))))
        mat_mut(variables, n_samples, rng)
        scipy.io.savemat(p, variables)
        mutants.append(Mutant(p, "mat", name))
    for name, mut in _mat73_mutations(outside).items():
        p = fresh("mat73", name)
        mut(p, rng)
        mutants.append(Mutant(p, "mat73", name))

    # sample problems any layout can carry, written by rubexp's own writer
    for layout in LAYOUTS:
        base_rec = good_record(n_samples, counts=False, seed=int(rng.integers(1000)))
        for label, value in (("nan_burst", np.nan), ("inf_burst", np.inf)):
            p = fresh(layout, label, _burst(base_rec, rng, value))
            mutants.append(Mutant(p, layout, label))
        short = good_record(int(rng.integers(1, 10)), seed=3)
        p = fresh(layout, "few_samples", short)
        mutants.append(Mutant(p, layout, "few_samples"))
        flat = _with(base_rec, acc_x=np.zeros(n_samples))
        p = fresh(layout, "flat_channel", flat)
        mutants.append(Mutant(p, layout, "flat_channel"))

    # byte-level damage of every layout: truncation, bit flips, an empty file
    for layout in LAYOUTS:
        for i in range(3):
            p = fresh(layout, f"truncated_{i}")
            _truncate(p, rng)
            mutants.append(Mutant(p, layout, f"truncated_{i}"))
        for i, n_flips in enumerate((1, 8, 64)):
            p = fresh(layout, f"flipped_{n_flips}")
            _flip(p, rng, n_flips)
            mutants.append(Mutant(p, layout, f"flipped_{i}_{n_flips}"))
        p = fresh(layout, "empty")
        p.write_bytes(b"")
        mutants.append(Mutant(p, layout, "empty"))

    # the wrong extension: each layout's bytes under another layout's name
    for src, dst in (("hdf5", ".mat"), ("mat", ".h5"), ("mat73", ".h5"), ("hdf5", ".csv"),
                     ("mat", ".csv"), ("csv", ".h5"), ("hdf5", ".dat")):
        p = fresh(src, f"as{dst[1:]}")
        q = p.with_name(p.stem + "_renamed" + dst)
        p.rename(q)
        if src == "csv":
            p.with_suffix(".toml").rename(q.with_suffix(".toml"))
        mutants.append(Mutant(q, src, f"wrong_extension_{dst}"))

    rigs: list[Mutant] = []
    for i, (name, rig_mut) in enumerate(_rig_mutations().items()):
        p = rig_dir / f"rig_{i:03d}.toml"
        p.write_bytes(rig_mut(rig_text, rng))
        rigs.append(Mutant(p, "rig", name))
    return Corpus(run_dir=run_dir, good=tuple(good), mutants=tuple(mutants), rigs=tuple(rigs),
                  outside=outside)
