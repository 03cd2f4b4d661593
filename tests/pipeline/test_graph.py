"""The product graph computes what is asked and nothing else, and enforces declared needs."""

from __future__ import annotations

import pytest

from rubexp.pipeline import products as _products  # noqa: F401  (registers the products)
from rubexp.pipeline.graph import PRODUCTS, Context, closure
from rubexp.pipeline.products import OUTPUT_PRODUCTS


def test_only_whirl_needs_the_relative_orbit_but_no_regime_nor_eccentricity() -> None:
    """The whirl is the motion across the clearance: it needs the relative orbit (so the
    stator integration), but no runouts, features, regime, spectra or eccentricity."""
    need = closure(OUTPUT_PRODUCTS["whirl"])
    assert "whirl" in need and "rotor_spectrum" in need and "relative_lines" in need
    for heavy in ("eccentricity", "runout", "features", "regime", "spectra",
                  "stator_spectrum", "relative_spectrum"):
        assert heavy not in need


def test_regime_needs_integration() -> None:
    assert "stator_orbit" in closure(OUTPUT_PRODUCTS["regime"])


def test_every_need_is_a_product_of_same_or_enclosing_level() -> None:
    order = ("run", "record", "window")
    for p in PRODUCTS.values():
        for n in p.needs:
            assert n in PRODUCTS, (p.name, n)
            assert order.index(PRODUCTS[n].level) <= order.index(p.level), (p.name, n)


def test_undeclared_read_is_refused() -> None:
    from rubexp.pipeline.graph import product

    @product("_test_a", "run")
    def _a(ctx: Context) -> int:
        return 1

    @product("_test_b", "run", needs=())
    def _b(ctx: Context) -> int:
        return ctx["_test_a"] + 1  # not declared

    @product("_test_c", "run", needs=("_test_a",))
    def _c(ctx: Context) -> int:
        return ctx["_test_a"] + 2

    try:
        ctx = Context("run")
        assert ctx.get("_test_c") == 3
        assert ctx.computed == ["_test_a", "_test_c"]
        with pytest.raises(RuntimeError, match="does not declare"):
            ctx.get("_test_b")
    finally:
        for n in ("_test_a", "_test_b", "_test_c"):
            PRODUCTS.pop(n, None)
