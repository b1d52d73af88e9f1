"""A method's static declarations (filming, shape): read from its registration without building it, and the same
as the built method's."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import pytest

from methods import METHODS, MethodInfo, RewardMethod
from methods.base import Filming
from runtime.config import resolve_config
from runtime.run_parts import build_method
from tasks import get_task

FILMING = ["mvr", "vlm-rm", "roboclip", "furl"]
"""The methods that film, as registered (``films=True``)."""


def _runs() -> list[tuple[str, str | None]]:
    """Every registered method with each of its variants (None: the method as defined)."""
    return [(info.name, v) for info in METHODS.infos() for v in (None, *info.variants)]


def _default(method: str, variant: str | None) -> tuple[MethodInfo, Any, Any]:
    """The registration, a default run config (synthetic backbone) and window-close, for one method and variant."""
    cfg = resolve_config({"method": method, "variant": variant, "vlm.backbone": "synthetic"})
    return METHODS.info(method), cfg, get_task("cw10", "window-close")


def test_the_registrations_say_which_methods_film():
    assert [i.name for i in METHODS.infos() if i.films] == FILMING
    assert not METHODS.info("task-only").films and not METHODS.info("oracle").films


@pytest.mark.parametrize(("method", "variant"), _runs())
def test_films_agrees_with_the_declared_filming_of_every_method_and_variant(method, variant):
    info, cfg, task = _default(method, variant)
    assert info.films == (info.cls.declared_filming(cfg, task) is not None)
    assert info.films == (info.filming(cfg, task) is not None)


@pytest.mark.parametrize(("method", "variant"), _runs())
def test_the_declarations_are_what_the_built_method_holds(method, variant):
    """Behaviour is unchanged: the built method's filming and shape are its declarations, field for field."""
    info, cfg, task = _default(method, variant)
    built = build_method(cfg, task)
    assert built.filming == info.filming(cfg, task)
    assert built.shape == info.shape(cfg, task)
    assert built.camera_views() == ([] if built.filming is None else list(built.filming.views))


@pytest.mark.parametrize("method", [i.name for i in METHODS.infos()])
def test_reading_the_declarations_builds_nothing(method, monkeypatch):
    info, cfg, task = _default(method, None)

    def refuse(self: Any, *args: Any) -> None:
        raise AssertionError(f"{type(self).__name__} was built to read a declaration")

    monkeypatch.setattr(info.cls, "__init__", refuse)
    info.filming(cfg, task)
    info.shape(cfg, task)


def test_a_method_registered_as_filming_nothing_cannot_declare_filming():
    class Sneaky(RewardMethod):
        filming = Filming("synthetic", ("corner2",))

    METHODS.register("sneaky", Sneaky, title="Sneaky")
    try:
        info, cfg, task = METHODS.info("sneaky"), resolve_config({"method": "sneaky"}), get_task("cw10", "window-close")
        with pytest.raises(ValueError, match="'sneaky' declares filming.*registered with films=False"):
            info.filming(cfg, task)
    finally:
        METHODS.unregister("sneaky")


def test_the_probe_lists_the_filming_methods_from_the_registrations():
    from harness.probe.run import filming_methods

    assert filming_methods() == FILMING


def test_films_is_known_without_importing_any_method_class():
    """A listing reads ``films`` from the registration: the method modules (and torch) stay unimported."""
    code = ("import sys; from methods import METHODS; films = [i.name for i in METHODS.infos() if i.films]; "
            "loaded = [m for m in ('mvr', 'vlm_rm', 'roboclip', 'furl') if f'methods.{m}.method' in sys.modules]; "
            "print(films, loaded, 'torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == f"{FILMING} [] False"
