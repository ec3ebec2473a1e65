"""Fig. 2 (right) of Luding (2005) in a notebook's steps: ED with the TC
model and soft-sphere MD at the same contact time, against the J equation.

    python python/examples/fig2_right.py [out.png]

About 15-25 s on a shared 2-core machine (N = 1000, τ_c(0) = 0.3, one replica, to τ = 10;
the full figure is `hardsoft report fig2`). Draws one matplotlib figure if
matplotlib is installed, else prints the numbers.
"""

import sys

import numpy as np

import hardsoft
from hardsoft import theory

# %% One case of the built-in scene: both engines from the same initial state.
tau_c0 = 0.3
run = hardsoft.run(
    "fig2-right",
    set={"engines": ["ed", "md"], "replicas": 1, "particles": 1000, "ed.tau_c0": tau_c0, "md.tau_c0": tau_c0},
)
print(f"run folder: {run.dir}")

# %% E/E_τ of each engine, and of the third-order J solution.
curves = {}
for engine in ("ed", "md"):
    s = run.series(engine)
    ok = s["tau"] > 0
    curves[engine] = (s["tau"][ok], s["E"][ok] / theory.haff_energy(s["tau"][ok]))
tau = np.geomspace(curves["ed"][0][0], curves["ed"][0][-1], 200)
j = theory.j_solution(tau_c0, tau, ratio=True)

# %% The figure, or the numbers.
try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    plt = None

if plt is None:
    print("matplotlib is not installed: the numbers instead")
    print(f"{'tau':>10} {'ED E/E_tau':>12} {'MD E/E_tau':>12} {'J E/E_tau':>12}")
    t_ed, r_ed = curves["ed"]
    t_md, r_md = curves["md"]
    for k in range(0, len(t_ed), max(1, len(t_ed) // 15)):
        t = t_ed[k]
        md = np.interp(np.log(t), np.log(t_md), r_md)
        print(f"{t:10.4f} {r_ed[k]:12.5f} {md:12.5f} {theory.j_solution(tau_c0, t, ratio=True):12.5f}")
else:
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogx(*curves["ed"], "o", label=f"ED (TC), τc(0) = {tau_c0}")
    ax.semilogx(*curves["md"], "o", mfc="none", label="soft-sphere MD, same t_c")
    ax.semilogx(tau, j, "-", label="J equation (third order)")
    ax.axhline(1.0, color="grey", lw=0.8, label="Haff")
    ax.set_xlabel("τ")
    ax.set_ylabel("E / E_τ")
    ax.legend()
    out = sys.argv[1] if len(sys.argv) > 1 else "fig2_right.png"
    fig.savefig(out, dpi=120, bbox_inches="tight")
    print(f"wrote {out}")
