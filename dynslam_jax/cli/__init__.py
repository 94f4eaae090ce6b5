"""The ``dynslam`` command line (typer): one module per group of commands over library functions.
Known errors print one line on standard error and exit 1; Ctrl-C exits 130."""

from __future__ import annotations

from . import classify as _classify_commands  # noqa: F401  (each module registers its commands, in this order)
from . import scenes as _scene_commands  # noqa: F401
from . import mapping as _mapping_commands  # noqa: F401
from . import view as _view_commands  # noqa: F401
from .common import Command, app, errors_as_lines, interruptible, main, set_params, warnings_as_lines, with_executables
from .scenes import tune
from .view import PARAM_STAGES, param_stages

__all__ = ["app", "main", "tune", "set_params", "PARAM_STAGES", "param_stages"]

for _info in app.registered_commands:
    _info.callback = warnings_as_lines(interruptible(errors_as_lines(with_executables(_info.callback))))
    _info.cls = Command
