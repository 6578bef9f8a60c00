"""Instantiating the package's ``TemplateSystem`` classes without pydrake's stack walks.

pydrake's template machinery names the module that owns a new template object by walking
the interpreter stack: ``cpp_template._get_module_from_stack`` calls ``inspect.stack()``,
which reads a source line of every frame. ``TemplateSystem.define`` takes a ``scope=``
that skips it, but each instantiation (``Template_[None]``, a scalar conversion) then makes
two ``TemplateMethod`` objects (``ToScalarType``, ``ToScalarTypeMaybe``) whose module is
found the slow way, and pydrake offers no argument to pass it (SPEC 7, start-up: 33 such
walks cost 1.6 s of a 2.7 s ``srs-drake perturb``).

``instantiate`` runs one instantiation with that lookup answered from the frame's globals
(``sys._getframe``): the same module ``inspect.getmodule`` finds, for a frame of a module
that was imported, without reading any source. The replacement lives only for the
instantiation and is undone even if it raises.
"""

from __future__ import annotations

import contextlib
import sys
import threading
from collections.abc import Iterator
from types import ModuleType

_LOCK = threading.Lock()


def _module_of_frame(frame: int = 2) -> ModuleType | None:
    """The module of the frame ``frame`` levels above this call's caller's caller, as
    ``cpp_template._get_module_from_stack(frame)`` returns it (index 0 is the lookup
    function itself, as in ``inspect.stack()``)."""
    caller = sys._getframe(frame)
    return sys.modules.get(caller.f_globals.get("__name__", ""))


@contextlib.contextmanager
def module_lookup_by_frame() -> Iterator[None]:
    """Answer pydrake's module lookups from frame globals inside the block (module doc)."""
    from pydrake.common import cpp_template

    with _LOCK:
        original = cpp_template._get_module_from_stack
        cpp_template._get_module_from_stack = _module_of_frame
        try:
            yield
        finally:
            cpp_template._get_module_from_stack = original


def instantiate(template):
    """Every instantiation of ``template`` (one per scalar type), made with pydrake's module
    lookups answered from frame globals (module doc); returns the default (float) one.
    All of them, because constructing a system with one positional argument makes pydrake
    check it against each instantiation (``TemplateSystem._check_if_copying``), which would
    otherwise make the rest then, the slow way."""
    with module_lookup_by_frame():
        for param in template.param_list:
            template.get_instantiation(param)
        return template[None]
