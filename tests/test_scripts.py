"""The command-line tools in ``scripts/``: each imports against the package as it is and parses its ``--help``.

They import the package's modules, private ones included (``crane_mjx.learn._brax``, the wrappers), so a
rename in the package breaks them silently unless something imports them; this does, in the test process,
without running a measurement. The research diagnostics are archived with their outputs in
``experiments/diagnostics/`` and run at the commit each names, so they are not imported here.
"""

from __future__ import annotations

import importlib.util
import pathlib
import sys

import pytest

SCRIPTS = pathlib.Path(__file__).resolve().parents[1] / "scripts"
PYTHON_SCRIPTS = sorted(SCRIPTS.glob("*.py"))


def _load(path: pathlib.Path):
    spec = importlib.util.spec_from_file_location(f"crane_mjx_script_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(path.parent))  # scripts import their siblings by name
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(path.parent))
    return module


def test_scripts_are_found():
    assert len(PYTHON_SCRIPTS) >= 8, PYTHON_SCRIPTS


@pytest.mark.parametrize("path", PYTHON_SCRIPTS, ids=lambda p: p.name)
def test_script_imports_and_parses_help(path, capsys):
    module = _load(path)
    assert callable(getattr(module, "main", None)), f"{path.name} has no main(argv)"
    with pytest.raises(SystemExit) as exit_info:
        module.main(["--help"])
    assert exit_info.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_scripts_folder_holds_no_diagnostics():
    assert not (SCRIPTS / "diagnostics").exists(), "research diagnostics live beside their outputs"
