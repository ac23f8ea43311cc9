"""Bytes and flops one time step moves and computes, per stage of the force pipeline, counted from
the kernels' data flow; bench/report.py turns them into each step benchmark's roofline bound
(bytes against the measured STREAM triad, flops against the measured FMA peak).

THE ONE PLACE TO UPDATE when the pipeline changes (kernels/, core/step/system.cpp): edit the rows of
STAGES. Each row is (scene, stage, unit, bytes read, bytes written, flops, what is streamed):
  scene  "granular", "bonded" or "frictionless": the stages each step benchmark scene runs
         ("bonded" runs the granular rows too, plus its own; "frictionless", the granular scene
         with friction 0 and no spins, runs only its own rows);
  unit   "particle", "pair" or "bond": multiplied by 1, the unbonded pairs per particle
         (pairs_per_particle - bonds_per_particle, the benchmarks' counters: the pair list holds
         one pair per bond behind the unbonded ones, and the bond kernel runs those) or
         bonds_per_particle, to give per particle-step figures.
Counting conventions, so that the bound is consistent with the STREAM figure it divides:
  * a column element streamed once per stage counts once (a read-modify-write counts in both
    columns); write-allocate reads are not counted (STREAM's triad does not count them either);
  * particle columns that the force kernels gather through i and j are counted once per particle
    (the Morton order keeps a particle's lines in cache across its ~6 items); the j-side reads
    of the gather are counted once per item (24 B force + 24 B torque per side);
  * flops: + - * and FMA halves as 1 each, sqrt and division as 1 (their latency is not flops);
  * the neighbour rebuild (every ~50-70 steps) is not in the table: it is the gap between the
    bound and the rate that rebuilds_per_step explains.
Counted for the force-block pipeline (Step 8): each block of 4096 particles in Morton order runs
the pairs and bonds whose lower end it holds and adds their forces straight into its particles
(in cache); the ~6 % of contributions to other blocks' particles are deferred and added after,
block by block. No per-item force columns, no CSR gather. Double precision, friction + periodic,
no plasticity (the benchmark scenes' features). The previous pipeline (per-item outputs
gathered through the CSR index, main at 50a3026) moved 140 B per pair in the kernel plus 104 B
in the gather; its rows are in git history.
"""

# fmt: off
STAGES = [
    # --- both scenes -------------------------------------------------------------------------
    # kick_drift_block: half-kick v += h f/m, w += h t/I; drift x += dt v; skin test against the
    # positions at the last build. In: v w f t (96) 1/m 1/I (16) flags (4) x (24) x0 (24).
    ("granular", "kick + drift + skin test", "particle", 164, 72, 32,
     "v,w,f,t,1/m,1/I,flags,x,x0 in; v,w,x out"),
    # the contact pass zeroes its block's f and t first (they are then accumulated in cache).
    ("granular", "force block: zero f, t", "particle", 0, 48, 0, "f,t out"),
    # contact kernel, particle side: x v w (72) radius (8) material (4) of i and j.
    ("granular", "contact kernel: particle gathers", "particle", 84, 0, 0,
     "x,v,w,R,material through i,j"),
    # contact kernel, pair side: i j (8) image shifts (2) shear history (24) active (1) in;
    # history (24) active (1) out, with streaming stores. contact_law ~180 flops, the two
    # accumulations 12.
    ("granular", "contact kernel: pair columns", "pair", 35, 25, 192,
     "i,j,sx,sy,fs,active in; fs,active out"),
    # ~6 % of the pairs have an end in another block: 52 B deferred (index, force, torque),
    # written and read back once.
    ("granular", "deferred cross-block adds", "pair", 3, 3, 1, "deferred entries"),
    # kick_block (no damping): v w f t 1/m 1/I flags in, v w out.
    ("granular", "second half-kick", "particle", 116, 48, 18,
     "v,w,f,t,1/m,1/I,flags in; v,w out"),
    # --- bonded scene only --------------------------------------------------------------------
    # bond kernel: i j (8) shifts (2) model (4) rbar (8) N S T B state (64) in; state (64)
    # broken flag (1) out; forces and moments accumulated in cache. bond_law ~220 flops + 12.
    ("bonded", "bond kernel: bond columns", "bond", 86, 65, 232,
     "i,j,sx,sy,model,rbar,N,S,T,B in; N,S,T,B,broken out"),
    # the bonded pair's contact, carried by the bond kernel on the bond's gathers and added
    # before its one scatter (2026-12-25): history (24) active (1) in and out; contact_law and
    # its constants ~192 flops, the statistics 12.
    ("bonded", "bond kernel: carried contact history", "bond", 25, 25, 204,
     "fs,active in; fs,active out"),
    ("bonded", "deferred cross-block adds", "bond", 3, 3, 1, "deferred entries"),
    # damp_batch inside damp_kick_block: material (4) for the damping table; f t rewritten,
    # the damping forces (48) kept for the energy account. v w f t are the kick's (counted).
    ("bonded", "local damping", "particle", 4, 96, 30, "material in; f,t and df,dt out"),
    # --- granular-frictionless scene (step/granular-frictionless/...) -------------------------
    # No friction, bonds, moments or spins: no w, t columns (System::fit_columns), the
    # translational kick only, and the frictionless contact kernel (no velocities, no history).
    # kick_drift_block<no rotation>: v f (48) 1/m (8) flags (4) x (24) x0 (24) in; v x out.
    ("frictionless", "kick + drift + skin test", "particle", 108, 48, 16,
     "v,f,1/m,flags,x,x0 in; v,x out"),
    ("frictionless", "force block: zero f", "particle", 0, 24, 0, "f out"),
    # contact kernel, particle side: x (24) radius (8) material (4) of i and j.
    ("frictionless", "contact kernel: particle gathers", "particle", 36, 0, 0,
     "x,R,material through i,j"),
    # pair side: i j (8) image shifts (2) in; active (1) out. The normal spring ~40 flops (the
    # separation, its root and quotient, the series spring, the force, |F| for the force sum),
    # the two accumulations 6.
    ("frictionless", "contact kernel: pair columns, no friction", "pair", 10, 1, 46,
     "i,j,sx,sy in; active out"),
    # deferred entries as in the granular scene (the torque slots are written, not added).
    ("frictionless", "deferred cross-block adds", "pair", 3, 3, 1, "deferred entries"),
    ("frictionless", "second half-kick", "particle", 60, 24, 9, "v,f,1/m,flags in; v out"),
]
# fmt: on

# Precision "float" (issue Step 8 item 3): the per-item state is stored in float, half the bytes
# of the rows above: (read, written) bytes fewer per item, by stage. The particle columns, the
# positions' double differences and the double accumulation are unchanged.
FLOAT_SAVED = {
    "contact kernel: pair columns": (12, 12),  # shear history 24 -> 12 B, in and out
    "bond kernel: bond columns": (32, 32),     # N S T B state 64 -> 32 B, in and out
    "bond kernel: carried contact history": (12, 12),  # shear history 24 -> 12 B
}


def per_particle_step(scene, pairs_per_particle, bonds_per_particle, precision="double"):
    """(bytes, flops) per particle-step of a step benchmark on `scene`."""
    free_pairs = max(pairs_per_particle - bonds_per_particle, 0.0)  # the contact pass's
    mult = {"particle": 1.0, "pair": free_pairs, "bond": bonds_per_particle}
    scenes = {"granular": ("granular",), "bonded": ("granular", "bonded"),
              "granular-frictionless": ("frictionless",)}[scene]
    b = f = 0.0
    for sc, stage, unit, rd, wr, fl, _ in STAGES:
        if sc in scenes:
            saved = FLOAT_SAVED.get(stage, (0, 0)) if precision == "float" else (0, 0)
            b += mult[unit] * (rd - saved[0] + wr - saved[1])
            f += mult[unit] * fl
    return b, f


if __name__ == "__main__":
    print(f"{'scene':9s} {'stage':36s} {'unit':8s} {'read':>5s} {'write':>5s} {'flops':>5s}")
    for row in STAGES:
        print(f"{row[0]:9s} {row[1]:36s} {row[2]:8s} {row[3]:5d} {row[4]:5d} {row[5]:5d}")
    for scene, pairs, bonds in (("granular", 3.0, 0.0), ("bonded", 3.0, 3.0),
                                ("granular-frictionless", 3.0, 0.0)):
        for precision in ("double", "float"):
            b, f = per_particle_step(scene, pairs, bonds, precision)
            print(f"{scene} ({precision} state): {b:.0f} B and {f:.0f} flops per particle-step "
                  f"at {pairs} pairs and {bonds} bonds per particle")
