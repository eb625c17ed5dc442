"""The wheel: built from the tracked files, installed outside the checkout, it finds its model."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _tracked_copy(dest: Path) -> None:
    files = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        check=True,
    ).stdout.split(b"\0")
    for name in filter(None, (f.decode() for f in files)):
        src, dst = ROOT / name, dest / name
        if not src.exists() and not src.is_symlink():
            continue  # deleted in the work tree
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst, follow_symlinks=False)


def test_wheel_runs_outside_the_checkout(tmp_path):
    clone = tmp_path / "clone"
    _tracked_copy(clone)
    dist = tmp_path / "dist"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            str(dist),
            str(clone),
        ],
        check=True,
        capture_output=True,
    )
    (wheel,) = dist.glob("agrosim-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "agrosim/model/data/agrorobot.xml" in names
    assert "agrosim/model/data/scene.xml" in names
    assert "agrosim/model/data/drives/servo_harmonic.toml" in names
    site = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--target",
            str(site),
            str(wheel),
        ],
        check=True,
        capture_output=True,
    )
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    env.pop("AGROSIM_MODEL", None)
    where = subprocess.run(
        [sys.executable, "-c", "import agrosim.model as m; print(m.model_path())"],
        cwd=empty,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert where.startswith(str(site)), where
    r = subprocess.run(
        [sys.executable, "-m", "agrosim.cli", "simulate", "--variant", "I"],
        cwd=empty,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    assert "5.7165" in r.stdout  # variant I's max |Δp_z| [mm] (the README rounds it to 5.717)
    r = subprocess.run(
        [sys.executable, "-m", "agrosim.cli", "simulate", "--variant", "I", "--drive",
         "servo_harmonic", "--engine", "analytic-rk4"],
        cwd=empty,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )  # fmt: skip
    assert r.returncode == 0 and "peak |τ_m| [N·m]" in r.stdout, r.stderr  # the preset is data
    assert list(empty.iterdir()) == []
