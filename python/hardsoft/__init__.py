"""hardsoft: freely cooling granular gases, event-driven hard spheres (ED,
the TC model) and soft-sphere MD, checked against kinetic theory.

The same Rust code as the ``hardsoft`` program, from Python:

- :func:`run` a scene (a file, a built-in name or a dict) into a run folder,
  :func:`open_run` any run folder; :class:`Run` gives its series as numpy
  arrays, its summary and provenance as dicts, its initial state, cluster
  series and snapshots;
- :class:`EdEngine` and :class:`MdEngine` step by step;
- :mod:`hardsoft.theory`: Haff's law, t_E, g_D, the J equation, Eq. (6), the
  2D equation of state, vectorised over numpy arrays;
- :func:`validate` (the gates) and :func:`report`.

Errors arrive as :class:`SceneError` (the scene's checks, with the CLI's
messages), :class:`EngineError` (overlap, collapse guard, unstable step) or
:class:`HardsoftError`; Ctrl-C in a long call raises KeyboardInterrupt.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from . import _hardsoft
from . import theory
from ._hardsoft import EdEngine, EngineError, HardsoftError, MdEngine, SceneError

__version__ = _hardsoft.__version__

__all__ = [
    "run",
    "resume",
    "open_run",
    "Run",
    "EdEngine",
    "MdEngine",
    "theory",
    "validate",
    "report",
    "scenes",
    "resolve_scene",
    "HardsoftError",
    "SceneError",
    "EngineError",
]

#: The engines a run folder may hold a series of, ``<engine>.csv``.
ENGINES = ("ed", "md", "lammps", "liggghts")


def run(scene, out=None, set=None, force=False, quiet=True, state=None, frame=None):
    """Run a scene, as ``hardsoft run SCENE`` does, and return its :class:`Run`.

    scene: a scene file's path, a built-in scene's name (``"hcs-3d"``; see
        :func:`scenes`), or a dict with the keys of the TOML file
        (``{"dim": 3, "particles": 1000, "stop": {"tau": 5.0}, ...}``). It is
        checked by the same code as the CLI's, and a bad one raises
        :class:`SceneError` with the same message (naming the key).
    out: the run folder (a new temporary folder when None).
    set: dotted keys as ``--set`` takes them, ``{"stop.tau": 5, "md.tau_c0": 0.1}``.
    force: overwrite a folder that already holds a run.
    quiet: no progress bars.
    state, frame: start from this file (``--state``, ``--frame``).

    The run goes on with the GIL released; Ctrl-C stops it after its
    checkpoint (continue with :func:`resume`) and raises KeyboardInterrupt.
    """
    if out is None:
        out = tempfile.mkdtemp(prefix="hardsoft-run-")
    d = _hardsoft.run_scene(
        scene,
        os.fspath(out),
        set=set,
        force=force,
        quiet=quiet,
        state=None if state is None else os.fspath(state),
        frame=frame,
    )
    return Run(d)


def resume(dir, quiet=True):
    """Continue an interrupted run from its checkpoint (``hardsoft run --resume DIR``)."""
    return Run(_hardsoft.resume_run(os.fspath(dir), quiet=quiet))


def open_run(dir):
    """The :class:`Run` of any run folder: run, merged, imported or recorded."""
    d = Path(dir)
    if not d.is_dir():
        raise HardsoftError(f"{d}: not a folder")
    return Run(d)


def scenes():
    """The built-in scenes: name → TOML text (``hardsoft scenes --print NAME``)."""
    return _hardsoft.builtin_scenes()


def resolve_scene(scene, set=None):
    """The scene, checked, with its defaults filled in, as TOML text."""
    return _hardsoft.resolve_scene(scene, set=set)


def validate(suite="ci", out=None):
    """Run the gates of ``suite`` ("ci", "full", "stress") as ``hardsoft validate``
    does, into ``out`` (a temporary folder when None); return each gate's
    result as a dict: ``id``, ``passed``, ``value``, ``tolerance``, ``metric``,
    ``reason``, ``wall_s``, ``detail`` and ``error`` where it could not be measured."""
    if out is None:
        out = tempfile.mkdtemp(prefix="hardsoft-validate-")
    return _hardsoft.validate_suite(suite, os.fspath(out))


def report(target, out=None, quick=False, set=None, quiet=True):
    """Write the report of ``target`` (a scene, a report name such as ``fig2``,
    or a run folder) as ``hardsoft report`` does, running what is missing;
    return the path of its ``report.html`` (``report.md`` lies beside it)."""
    return Path(
        _hardsoft.write_report(
            os.fspath(target), None if out is None else os.fspath(out), quick=quick, set=set, quiet=quiet
        )
    )


class Run:
    """A run folder, read by the Rust run-folder reader.

    ``Run.dir`` is the folder; :meth:`series` an engine's columns;
    :attr:`summary`, :attr:`provenance` its records; :meth:`initial_state`,
    :meth:`clusters`, :meth:`cluster_sizes`, :meth:`snapshots` where present;
    :meth:`case` and :meth:`replica` open the folders of a sweep's cases and
    of replicas.
    """

    def __init__(self, dir):
        self.dir = Path(dir)

    def __repr__(self):
        return f"Run({str(self.dir)!r})"

    def __fspath__(self):
        return os.fspath(self.dir)

    @property
    def engines(self):
        """The engines with a series in this folder (``ed``, ``md``, ...)."""
        return [e for e in ENGINES if (self.dir / f"{e}.csv").is_file()]

    def series(self, engine="ed"):
        """The engine's series: column name → numpy float64 array (NaN where a
        row has no value), in the file's column order (``t``, ``tau``, ``E``,
        ``fc``, ...). Values are the f64 the run wrote, to the last bit."""
        path = self.dir / f"{engine}.csv"
        if not path.is_file():
            raise HardsoftError(f"{self.dir} has no series of `{engine}` (engines here: {', '.join(self.engines) or 'none'})")
        return _hardsoft.read_table(os.fspath(path))

    def frame(self, engine="ed"):
        """:meth:`series` as a pandas DataFrame (needs pandas, which hardsoft
        does not depend on)."""
        try:
            import pandas
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Run.frame needs pandas: pip install pandas, or use Run.series") from e
        return pandas.DataFrame(self.series(engine))

    def _json(self, name):
        path = self.dir / name
        if not path.is_file():
            raise HardsoftError(f"{self.dir} has no {name}")
        return _hardsoft.read_json(os.fspath(path))

    @property
    def summary(self):
        """``summary.json`` as a dict."""
        return self._json("summary.json")

    @property
    def provenance(self):
        """``provenance.json`` as a dict."""
        return self._json("provenance.json")

    @property
    def scene(self):
        """The resolved scene, ``scene.toml``, as text."""
        return (self.dir / "scene.toml").read_text()

    def initial_state(self):
        """The shared initial state (``initial_state.txt``, checked against its
        SHA-256): a dict with ``positions`` and ``velocities`` (N × D, by
        particle id), ``box``, ``diameter``, ``mass``, ``time``, ``dim``, ``meta``.
        It can be given to :class:`EdEngine` / :class:`MdEngine` as ``state=``."""
        return _hardsoft.read_state(os.fspath(self.dir / "initial_state.txt"))

    def clusters(self):
        """``clusters.csv`` (scenes with ``[observe] clusters``) as column → array."""
        return _hardsoft.read_table(os.fspath(self.dir / "clusters.csv"))

    def cluster_sizes(self):
        """``cluster_sizes.csv`` as column → array."""
        return _hardsoft.read_table(os.fspath(self.dir / "cluster_sizes.csv"))

    def snapshots(self):
        """The snapshots (``snapshots/tau_<τ>.xyz``): a dict τ → configuration
        (``positions`` N × 3, ``velocities``, ``bounds``, ...), τ ascending."""
        d = self.dir / "snapshots"
        out = {}
        if d.is_dir():
            for p in sorted(d.glob("tau_*.xyz")):
                out[float(p.stem[len("tau_"):])] = _hardsoft.read_configuration(os.fspath(p))
        return dict(sorted(out.items()))

    @property
    def cases(self):
        """The case folders of a sweep (``key=value``), by name."""
        return sorted(p.name for p in self.dir.iterdir() if p.is_dir() and "=" in p.name)

    def case(self, name):
        """The :class:`Run` of one case of a sweep."""
        return Run(self.dir / name)

    def replica(self, k):
        """The :class:`Run` of replica ``k`` (when the scene has replicas > 1)."""
        return Run(self.dir / "replicas" / str(k))
