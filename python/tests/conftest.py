"""Shared fixtures: the CLI binary the package is compared with, and runs
that several tests read."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

import hardsoft

REPO = Path(__file__).resolve().parents[2]


def cli_binary():
    """The `hardsoft` program of this repository: $HARDSOFT_CLI, else the
    release build under $CARGO_TARGET_DIR or target/."""
    if os.environ.get("HARDSOFT_CLI"):
        return Path(os.environ["HARDSOFT_CLI"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / "release" / "hardsoft"


@pytest.fixture(scope="session")
def cli():
    exe = cli_binary()
    if not exe.is_file():
        pytest.fail(f"no CLI binary at {exe}: build it with `cargo build --release` or set HARDSOFT_CLI")

    def run(*args, env=None, check=True):
        e = dict(os.environ)
        e.update(env or {})
        p = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True, env=e)
        if check and p.returncode != 0:
            raise AssertionError(f"hardsoft {' '.join(map(str, args))}: status {p.returncode}\n{p.stderr}")
        return p

    return run


@pytest.fixture(scope="session")
def hcs3d(tmp_path_factory, cli):
    """`hardsoft.run("hcs-3d")` and `hardsoft run hcs-3d`, side by side (the
    CLI in a subprocess while Python runs: about 15 s each on one core)."""
    base = tmp_path_factory.mktemp("hcs3d")
    exe = cli_binary()
    proc = subprocess.Popen(
        [str(exe), "run", "hcs-3d", "--out", str(base / "cli"), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    run = hardsoft.run("hcs-3d")
    _, err = proc.communicate()
    assert proc.returncode == 0, err
    yield run, base / "cli"
    shutil.rmtree(run.dir, ignore_errors=True)


def small_scene(**over):
    """A small 3D scene as a dict: N = 1000, ν = 0.25, r = 0.9, seconds to run."""
    s = {
        "dim": 3,
        "particles": 1000,
        "volume_fraction": 0.25,
        "restitution": 0.9,
        "seed": 7,
        "engines": ["ed"],
        "init": {"thermalize_collisions": 20},
        "stop": {"tau": 5.0},
        "ed": {"tau_c0": 0.3},
        "output": {"samples": 30, "spacing": "log"},
    }
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(s.get(k), dict):
            s[k] = {**s[k], **v}
        else:
            s[k] = v
    return s
