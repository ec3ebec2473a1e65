"""The acceptance checks of the Python package against the CLI: the same
scene code, engines, theory and files, to the last bit where the claim is
bitwise."""

import _thread
import csv
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import hardsoft
from hardsoft import theory

from conftest import small_scene


def bits(a):
    """An array's exact bit patterns, for comparisons to the last bit."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def csv_column(path, name):
    """A column of a CSV the CLI wrote, parsed by Python's own float() (an
    independent reader: float() rounds correctly, so the f64 is the one the
    17-digit text stands for)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return np.array([float(r[name]) if r[name] != "" else np.nan for r in rows])


# --------------------------------------------------------------- runs


def test_run_hcs3d_gives_the_cli_energy_series_to_the_last_bit(hcs3d):
    run, cli_dir = hcs3d
    s = run.series("ed")
    assert list(s)[:5] == ["t", "tau", "E", "fc", "collisions_per_particle"]
    e_cli = csv_column(cli_dir / "ed.csv", "E")
    assert len(s["E"]) == len(e_cli) > 100
    np.testing.assert_array_equal(bits(s["E"]), bits(e_cli))
    # The whole file, byte for byte (only provenance names its command line).
    assert (run.dir / "ed.csv").read_bytes() == (cli_dir / "ed.csv").read_bytes()
    assert (run.dir / "initial_state.txt").read_bytes() == (cli_dir / "initial_state.txt").read_bytes()


def test_run_records_and_initial_state(hcs3d):
    run, _ = hcs3d
    summary = run.summary
    assert summary["status"] == "ok"
    assert summary["engines"]["ed"]["status"] == "ok"
    prov = run.provenance
    assert prov["seed"] == 1 and prov["git_commit"] == hardsoft._hardsoft.GIT_COMMIT
    assert run.engines == ["ed"]
    st = run.initial_state()
    assert st["positions"].shape == (8000, 3) and st["velocities"].shape == (8000, 3)
    assert st["dim"] == 3 and st["box"] > 0
    # Haff's law holds for hcs-3d within a few per cent up to τ = 10 (its gate).
    s = run.series("ed")
    ok = s["tau"] > 0
    ratio = s["E"][ok] / theory.haff_energy(s["tau"][ok])
    assert np.all(np.abs(ratio - 1) < 0.05)


def test_frame_needs_pandas_only_when_called(hcs3d):
    run, _ = hcs3d
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pandas"):
            run.frame("ed")
    else:
        df = run.frame("ed")
        np.testing.assert_array_equal(bits(df["E"].to_numpy()), bits(run.series("ed")["E"]))


def test_unknown_key_in_a_dict_scene_is_a_scene_error_naming_it(cli, tmp_path):
    with pytest.raises(hardsoft.SceneError, match="partciles"):
        hardsoft.run(small_scene(partciles=10), out=tmp_path / "a")
    # The same message as the CLI's for the same key in a file.
    toml = tmp_path / "bad.toml"
    toml.write_text('dim = 3\npartciles = 10\n')
    with pytest.raises(hardsoft.SceneError) as e:
        hardsoft.run(toml, out=tmp_path / "b")
    p = cli("run", toml, "--out", tmp_path / "c", check=False)
    assert p.returncode != 0
    assert p.stderr.strip() == f"hardsoft: error: {e.value}"
    # A value out of range, through set= as through --set.
    with pytest.raises(hardsoft.SceneError, match="restitution"):
        hardsoft.run(small_scene(), out=tmp_path / "d", set={"restitution": 1.5})
    with pytest.raises(hardsoft.SceneError, match="no scene file and no built-in scene"):
        hardsoft.run("no-such-scene")


def test_set_changes_the_scene_as_the_cli_does(cli, tmp_path):
    text = hardsoft.resolve_scene("hcs-3d", set={"stop.tau": 2.5, "particles": 1000})
    assert "tau = 2.5" in text and "particles = 1000" in text


# ------------------------------------------------------------ engines


def test_ed_in_ten_uneven_pieces_ends_where_one_advance_does():
    scene = small_scene()
    start = hardsoft.EdEngine(scene).state()
    one = hardsoft.EdEngine(scene, state=start)
    pieces = hardsoft.EdEngine(scene, state=start)
    t_end = 4.0  # about 25 collisions per particle
    rng = np.random.default_rng(3)
    stops = np.sort(rng.uniform(0, t_end, 9))
    stops = np.append(stops, t_end)
    assert len(stops) == 10
    one.advance(t_end)
    for t in stops:
        pieces.advance(t)
        # Reading the state does not change it.
        pieces.positions
    assert pieces.time == one.time == t_end
    assert pieces.collisions == one.collisions > 5_000
    np.testing.assert_array_equal(bits(pieces.positions), bits(one.positions))
    np.testing.assert_array_equal(bits(pieces.velocities), bits(one.velocities))
    assert pieces.kinetic_energy == one.kinetic_energy
    np.testing.assert_array_equal(pieces.particle_collisions(), one.particle_collisions())


def test_md_from_numpy_arrays_gives_the_cli_md_csv(cli, tmp_path):
    scene = small_scene(engines=["md"], particles=500, md={"tau_c0": 0.3}, stop={"tau": 2.0},
                        output={"samples": 12, "spacing": "log"})
    path = tmp_path / "md.toml"
    path.write_text(hardsoft.resolve_scene(scene))
    cli("run", path, "--out", tmp_path / "cli", "--quiet")
    init = hardsoft.open_run(tmp_path / "cli").initial_state()
    md = hardsoft.MdEngine(scene, positions=np.array(init["positions"]), velocities=np.array(init["velocities"]),
                           box=init["box"])
    k0 = md.kinetic_energy
    t = csv_column(tmp_path / "cli" / "md.csv", "t")
    e_cli = csv_column(tmp_path / "cli" / "md.csv", "E")
    e = []
    for tk in t:
        md.advance(tk)
        assert md.time == tk
        e.append(md.kinetic_energy / k0)
    np.testing.assert_array_equal(bits(np.array(e)), bits(e_cli))
    assert md.collisions > 0


def test_engine_errors_arrive_with_the_engine_message():
    # Two particles in a box of side 10.2 (ν = 0.001).
    scene = small_scene(particles=2, volume_fraction=0.001, engines=["md"], md={"tau_c0": 0.3})
    pos = np.array([[1.0, 1.0, 1.0], [1.2, 1.0, 1.0]])  # 0.2 apart, σ = 1: overlap 0.8 σ
    vel = np.zeros((2, 3))
    with pytest.raises(hardsoft.EngineError, match="initial state") as e:
        hardsoft.MdEngine(scene, positions=pos, velocities=vel)
    assert "overlap" in str(e.value) and "max_overlap" in str(e.value)
    pos = np.array([[1.0, 1.0, 1.0], [5.0, 5.0, 5.0]])
    assert issubclass(hardsoft.EngineError, hardsoft.HardsoftError)
    with pytest.raises(ValueError, match="columns"):
        hardsoft.EdEngine(scene, positions=pos[:, :2], velocities=vel[:, :2])


def test_ctrl_c_in_a_long_advance_leaves_the_engine_usable():
    scene = small_scene(restitution=0.99, ed={"tau_c0": 0.0})
    start = hardsoft.EdEngine(scene).state()
    a = hardsoft.EdEngine(scene, state=start)
    b = hardsoft.EdEngine(scene, state=start)
    # Far beyond what a test can run: only the interrupt ends this call.
    t_far = 1e7
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    begun = time.monotonic()
    try:
        with pytest.raises(KeyboardInterrupt):
            a.advance(t_far)
    finally:
        # Should the call end first, no stray interrupt may hit pytest.
        timer.cancel()
    timer.join()
    assert time.monotonic() - begun < 3, "Ctrl-C was noticed late"
    assert 0 < a.time < t_far and a.collisions > 0
    # Usable, and where an uninterrupted engine is, to the bit.
    t_mid = a.time + 1.0
    a.advance(t_mid)
    b.advance(t_mid)
    assert a.collisions == b.collisions
    np.testing.assert_array_equal(bits(a.positions), bits(b.positions))
    np.testing.assert_array_equal(bits(a.velocities), bits(b.velocities))


def test_ctrl_c_in_a_run_leaves_its_checkpoint_and_the_next_run_goes_on(tmp_path):
    out = tmp_path / "long"
    # N = 8000 to τ = 10^5 at r = 0.99: (6/λ) ln(1 + τ) ≈ 3500 collisions
    # per particle, 2.8·10^7 in all, tens of seconds on the fastest CPU
    # measured (N = 1000 to τ = 1000 took under a second on a Zen 5): only
    # the interrupt ends it.
    long = small_scene(particles=8000, restitution=0.99, stop={"tau": 1e5})
    timer = threading.Timer(1.0, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            hardsoft.run(long, out=out)
    finally:
        timer.cancel()
    timer.join()
    assert (out / "checkpoint").is_dir() and not (out / "summary.json").exists()
    # The stop request is withdrawn: the next run in this process finishes.
    run = hardsoft.run(small_scene(stop={"tau": 1.0}), out=tmp_path / "next")
    assert run.summary["status"] == "ok"


def test_checkpoint_round_trip_and_the_cli_snapshot(cli, tmp_path):
    scene = small_scene()
    a = hardsoft.EdEngine(scene)
    a.advance(1.0)
    a.save_checkpoint(tmp_path / "ed.ckpt")
    b = hardsoft.EdEngine.load_checkpoint(tmp_path / "ed.ckpt", scene=scene)
    assert b.checkpoint() == a.checkpoint() == (tmp_path / "ed.ckpt").read_bytes()
    a.advance(3.0)
    b.advance(3.0)
    np.testing.assert_array_equal(bits(a.positions), bits(b.positions))
    assert b.tau == a.tau is not None
    # The CLI's snapshot of an ED task in progress opens with the same
    # encoding of the engine: loaded here, saved again, the same bytes, and
    # continued, the same E as the CLI's resumed run.
    scene = small_scene(restitution=0.99)  # some 10 polls of the ED task
    path = tmp_path / "s.toml"
    path.write_text(hardsoft.resolve_scene(scene))
    out = tmp_path / "cli"
    # The test hook stops the run at the k-th poll (thermalization polls
    # first): the k that falls into the ED task, found by trying.
    snaps = []
    for k in [120, 110, 130, 100, 140, 90, 150, 200, 300]:
        p = cli("run", path, "--out", out, "--quiet", "--force", env={"HARDSOFT_STOP_AFTER_POLLS": str(k)},
                check=False)
        snaps = sorted((out / "checkpoint").glob("*-ed.ckpt"))
        if snaps:
            break
    assert snaps and "interrupted" in p.stderr, p.stderr
    raw = snaps[0].read_bytes()
    ed = hardsoft.EdEngine.load_checkpoint(snaps[0], scene=scene)
    mine = ed.checkpoint()
    header, digest = 16, 32  # magic and length; SHA-256
    assert raw[:8] == mine[:8]
    assert mine[header:-digest] == raw[header:header + len(mine) - header - digest]
    cli("run", "--resume", out, "--quiet")
    t = csv_column(out / "ed.csv", "t")
    e_cli = csv_column(out / "ed.csv", "E")
    k0 = hardsoft.EdEngine(scene, state=str(out / "initial_state.txt")).kinetic_energy
    later = t > ed.time
    e = []
    for tk in t[later]:
        ed.advance(tk)
        e.append(ed.kinetic_energy / k0)
    np.testing.assert_array_equal(bits(np.array(e)), bits(e_cli[later]))


# ------------------------------------------------------------- theory


def test_theory_is_the_rust_functions_vectorised():
    tau = np.array([0.0, 0.5, 3.0, 100.0])
    np.testing.assert_array_equal(theory.haff_energy(tau), 1.0 / (1.0 + tau) ** 2)
    assert theory.haff_energy(3.0) == theory.haff_energy(tau)[2]
    # docs/physics.md check values of Eq. (5) (T = m = 1, σ = 1, ν = 0.25).
    assert abs(theory.enskog_time(2, 0.25) - 0.55972) < 1e-5
    assert abs(theory.enskog_time(3, 0.25) - 0.14243) < 1e-4 * 0.14243
    nu = np.linspace(0.05, 0.5, 10)
    g3 = theory.contact_probability(3, nu)
    np.testing.assert_allclose(g3, (1 - nu / 2) / (1 - nu) ** 3, rtol=1e-15)
    np.testing.assert_array_equal(theory.g3(nu), g3)
    np.testing.assert_allclose(theory.g2(nu), (1 - 7 * nu / 16) / (1 - nu) ** 2, rtol=1e-15)
    # The global equation of state equals the fluid branch below ν = 0.5.
    np.testing.assert_allclose(theory.pressure_global_2d(nu), theory.pressure_elastic(2, nu), rtol=1e-6)
    # Eq. (6) with Haff's E is the HCS collision frequency.
    np.testing.assert_allclose(theory.eq6(theory.haff_energy(tau), 0.3), theory.haff_collision_frequency(tau, 0.3),
                               rtol=1e-15)
    # J equation: τ_c(0) = 0 is Haff; the TC solution lies above E_τ; Ψ_LM differs.
    np.testing.assert_allclose(theory.j_solution(0.0, tau[1:]), theory.haff_energy(tau[1:]), rtol=1e-9)
    r3 = theory.j_solution(0.3, tau[1:], ratio=True)
    rlm = theory.j_solution(0.3, tau[1:], psi="luding_mcnamara", ratio=True)
    assert np.all(r3 > 1) and np.all(rlm > 1) and np.all(r3 != rlm)
    with pytest.raises(ValueError, match="psi"):
        theory.j_solution(0.3, tau, psi="fourth")


def test_j_solution_agrees_with_the_cli_report(cli, tmp_path):
    scene = small_scene(stop={"tau": 10.0})
    path = tmp_path / "j.toml"
    path.write_text(hardsoft.resolve_scene(scene))
    out = tmp_path / "run"
    cli("run", path, "--out", out, "--quiet")
    cli("report", out, "--quiet")
    md = (out / "report.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| 0.3 |") and "at τ" in line)
    cells = [c.strip() for c in row.strip("|").split("|")]
    # "J (third order) peak": the J curve's largest E/E_τ and where.
    s = hardsoft.open_run(out).series("ed")
    tau_max = np.nanmax(s["tau"]) * 1.001
    jt, jq = theory.j_peak(0.3, tau_max)
    assert cells[2] == f"{jq:.4f} at τ = {jt:.2f}"
    grid = np.linspace(max(jt - 0.5, 0), jt + 0.5, 2001)
    assert abs(theory.j_solution(0.3, grid, ratio=True, tau_max=tau_max).max() - jq) < 1e-6
    # "largest E_ED/E_J − 1": the J curve at every sampled τ, against the ED.
    ok = (s["tau"] > 0) & np.isfinite(s["tau"])
    d = s["E"][ok] / theory.j_solution(0.3, s["tau"][ok], tau_max=tau_max) - 1
    k = np.argmax(np.abs(d))
    assert cells[3].startswith(f"{d[k]:+.4f} at τ = {s['tau'][ok][k]:.2f}")
    # hardsoft.report writes the same report.
    html = hardsoft.report(out)
    assert html == out / "report.html" and html.is_file()


def test_docstrings_for_help():
    assert "built-in scene" in hardsoft.run.__doc__
    assert hardsoft.EdEngine.__doc__ and "TC model" in hardsoft.EdEngine.__doc__
    assert hardsoft.EdEngine.advance.__doc__
    assert theory.j_solution.__doc__ and "Eq. (7)" in theory.j_solution.__doc__
    assert Path(hardsoft.__file__).with_name("py.typed").exists()
    assert Path(hardsoft.__file__).with_name("_hardsoft.pyi").exists()


def test_clusters_and_snapshots_of_a_2d_run(tmp_path):
    scene = {
        "dim": 2,
        "particles": 900,
        "volume_fraction": 0.25,
        "restitution": 0.9,
        "engines": ["ed"],
        "init": {"thermalize_collisions": 20},
        "stop": {"tau": 20.0},
        "ed": {"tau_c0": 0.01},
        "observe": {"clusters": True},
        "output": {"samples": 20, "snapshots": [1, 10]},
    }
    run = hardsoft.run(scene, out=tmp_path / "run")
    c = run.clusters()
    assert len(c) > 1 and all(len(v) == len(c["tau"]) for v in c.values() if hasattr(v, "__len__"))
    assert len(run.cluster_sizes()) > 0
    snaps = run.snapshots()
    assert sorted(snaps) == [1.0, 10.0]
    for conf in snaps.values():
        assert conf["positions"].shape == (900, 3)
        assert np.all(conf["positions"][:, 2] == 0)
    st = run.initial_state()
    assert st["dim"] == 2 and st["positions"].shape == (900, 2)
    # The 2D engine from that state.
    ed = hardsoft.EdEngine(scene, state=st)
    ed.advance(1.0)
    assert ed.dim == 2 and ed.positions.shape == (900, 2) and ed.tau > 0
