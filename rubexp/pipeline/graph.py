"""The product graph: named products that declare what they need, computed lazily.

A product is a function of a :class:`Context` at one level (``run``, ``record`` or ``window``)
that may read only the products it declares in ``needs`` (checked at run time, so the declared
graph is the real one). Asking a context for a product computes it and everything below it
once, and nothing else: ``process --only whirl`` therefore never integrates an accelerometer.
Every computation is logged in ``Context.computed`` so tests and benchmarks can check it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from rubexp._validate import RubexpError

if TYPE_CHECKING:
    from rubexp.pipeline.settings import ProcessSettings
    from rubexp.record import Record
    from rubexp.rig import Rig

__all__ = ["Product", "Context", "product", "PRODUCTS", "closure"]

Level = Literal["run", "record", "window"]
_LEVELS: tuple[Level, ...] = ("run", "record", "window")


@dataclass(frozen=True)
class Product:
    """A node of the graph."""

    name: str
    level: Level
    needs: tuple[str, ...]
    compute: Callable[[Context], Any]
    doc: str


#: All registered products by name.
PRODUCTS: dict[str, Product] = {}


def product(name: str, level: Level, needs: Iterable[str] = ()) -> Callable[
        [Callable[[Context], Any]], Callable[[Context], Any]]:
    """Register ``fn`` as product ``name`` at ``level`` needing ``needs``."""

    def deco(fn: Callable[[Context], Any]) -> Callable[[Context], Any]:
        if name in PRODUCTS:
            raise RuntimeError(f"product {name!r} registered twice")
        PRODUCTS[name] = Product(name, level, tuple(needs), fn, (fn.__doc__ or "").strip())
        return fn

    return deco


def closure(names: Iterable[str]) -> set[str]:
    """Every product that ``names`` need, directly or not (``names`` included)."""
    out: set[str] = set()
    stack = list(names)
    while stack:
        n = stack.pop()
        if n in out:
            continue
        if n not in PRODUCTS:
            raise RubexpError(f"unknown product {n!r}", field="product",
                              expected="one of " + ", ".join(sorted(PRODUCTS)))
        out.add(n)
        stack.extend(PRODUCTS[n].needs)
    return out


class Context:
    """Values of products at one level, with the parent level's products reachable.

    The inputs are typed attributes, looked up through the enclosing levels: ``rig`` and
    ``settings`` (run), ``baseline`` (run: the stator-free records), ``raw_record`` (record:
    as read) and ``bounds`` (window: the ``(i0, i1)`` sample range in the record).

    Parameters
    ----------
    level : {"run", "record", "window"}
    parent : Context, optional
        The enclosing level (window -> record -> run).
    rig, settings, baseline, raw_record, bounds : optional
        The inputs this level adds.
    """

    def __init__(self, level: Level, parent: Context | None = None, *,
                 rig: Rig | None = None, settings: ProcessSettings | None = None,
                 baseline: Sequence[Record] | None = None, raw_record: Record | None = None,
                 bounds: tuple[int, int] | None = None) -> None:
        self.level = level
        self.parent = parent
        self._inputs: dict[str, Any] = {
            k: v for k, v in (("rig", rig), ("settings", settings), ("baseline", baseline),
                              ("raw_record", raw_record), ("bounds", bounds)) if v is not None}
        self._values: dict[str, Any] = {}
        self._current: list[Product] = []
        #: names of products computed in this context and below, in order (shared log)
        self.computed: list[str] = parent.computed if parent is not None else []

    def _input(self, key: str) -> Any:
        ctx: Context | None = self
        while ctx is not None:
            if key in ctx._inputs:
                return ctx._inputs[key]
            ctx = ctx.parent
        raise RuntimeError(f"no {key!r} in a {self.level} context or above it")

    @property
    def rig(self) -> Rig:
        """The run's rig."""
        return self._input("rig")  # type: ignore[no-any-return]

    @property
    def settings(self) -> ProcessSettings:
        """The processing settings."""
        return self._input("settings")  # type: ignore[no-any-return]

    @property
    def baseline(self) -> Sequence[Record]:
        """The run's stator-free records."""
        return self._input("baseline")  # type: ignore[no-any-return]

    @property
    def raw_record(self) -> Record:
        """The record as read (record level)."""
        return self._input("raw_record")  # type: ignore[no-any-return]

    @property
    def bounds(self) -> tuple[int, int]:
        """The window's sample range ``(i0, i1)`` in its record (window level)."""
        return self._input("bounds")  # type: ignore[no-any-return]

    def __getitem__(self, name: str) -> Any:
        if self._current:
            cur = self._current[-1]
            if name not in cur.needs:
                raise RuntimeError(f"product {cur.name!r} read {name!r}, which it does not "
                                   "declare in needs")
        return self._get(name)

    def _get(self, name: str) -> Any:
        p = PRODUCTS[name]
        if p.level != self.level:
            if _LEVELS.index(p.level) > _LEVELS.index(self.level) or self.parent is None:
                raise RuntimeError(f"product {name!r} ({p.level}) is not reachable from a "
                                   f"{self.level} context")
            return self.parent._get(name)
        if name not in self._values:
            self._current.append(p)
            try:
                self._values[name] = p.compute(self)
            finally:
                self._current.pop()
            self.computed.append(name)
        return self._values[name]

    def get(self, name: str) -> Any:
        """Compute (once) and return product ``name``, from outside any product."""
        return self._get(name)

    def has_value(self, name: str) -> bool:
        """Whether product ``name`` has been computed in this context."""
        return name in self._values
