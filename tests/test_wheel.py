"""The wheel installs one top-level name, ``hpsnet``, and every source file of the repository's packages.

The folders ``components/`` and ``steering/`` stay at the repository's top level but are installed as
``hpsnet.components`` and ``hpsnet.steering`` (pyproject's package-dir mapping): a wheel holding a
package ``components`` or ``steering`` would collide with any other distribution of that name in
site-packages.  The wheel is built from a copy of the working tree's sources in a temporary directory
(``pip wheel --no-deps``, about 10 s), so no ``build/`` folder is left in the repository and no stale
file of an earlier build can slip into it.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: repository folder -> the package it installs as
INSTALLED_AS = {"hpsnet": "hpsnet", "components": "hpsnet/components", "steering": "hpsnet/steering"}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> zipfile.ZipFile:
    out, src = tmp_path_factory.mktemp("wheel"), tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    for folder in INSTALLED_AS:
        shutil.copytree(ROOT / folder, src / folder, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(src)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (whl,) = out.glob("hpsnet-*.whl")
    return zipfile.ZipFile(whl)


def _dist_info(z: zipfile.ZipFile, name: str) -> str:
    (path,) = [n for n in z.namelist() if n.endswith(".dist-info/" + name)]
    return z.read(path).decode()


def test_the_only_top_level_name_is_hpsnet(wheel):
    tops = {n.split("/")[0] for n in wheel.namelist() if not n.split("/")[0].endswith((".dist-info", ".data"))}
    assert tops == {"hpsnet"}, tops
    assert _dist_info(wheel, "top_level.txt").split() == ["hpsnet"]


def test_every_source_file_is_in_the_wheel_under_hpsnet(wheel):
    """A subpackage left out of pyproject's package list would be missing from an installed hpsnet."""
    names = set(wheel.namelist())
    expected = set()
    for folder, target in INSTALLED_AS.items():
        for path in (ROOT / folder).rglob("*.py"):
            rel = path.relative_to(ROOT / folder)
            if "__pycache__" in rel.parts:
                continue
            if folder == "hpsnet" and rel.parts[0] in ("components", "steering"):
                continue
            expected.add(f"{target}/{rel.as_posix()}")
    missing = sorted(expected - names)
    assert not missing, f"not in the wheel: {missing}"
    assert "hpsnet/components/rotational.py" in names and "hpsnet/steering/plugin.py" in names


def test_entry_points_name_installed_modules(wheel):
    eps = _dist_info(wheel, "entry_points.txt")
    assert "hpsnet = hpsnet.cli.app:entry" in eps
    assert "steering = hpsnet.steering.plugin" in eps
    names = set(wheel.namelist())
    for line in eps.splitlines():
        if "=" in line:
            module = line.split("=", 1)[1].strip().split(":")[0]
            assert module.replace(".", "/") + ".py" in names, line
