# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Marginal-rigidity counting: every $z_c = 2f/g$
#
# The paper (section "Marginally Rigid State") counts $f$ balance conditions per grain and $g$
# constraints per contact; each contact is shared by two grains, so marginal rigidity is
# $z_c = 2f/g$.  This study evaluates the rule exactly (``symbolic.rigidity``) for all eight
# cases and confronts it with the values the paper states.  Everything here is exact.
#
# Run: `python studies/rigidity_counting.py [--fast|--full]` (both modes are identical).
# Time: 2 s in full mode (`elapsed_s` in the provenance of the committed result,
# commit 1083560, on the 2-core vm).

# %%
from _common import Study

from symbolic.rigidity import PAPER_VALUES, coordination_table, paper_disagreements

study = Study("rigidity_counting", "marginal-rigidity counting z_c = 2 f / g")

# %%
table = coordination_table()
for row in table:
    kind = ("rough" if row["rough"] else "smooth") + (
        " spherical" if row["spherical"] else " aspherical")
    print(f"d={row['dim']} {kind:18s} f={row['f']} g={row['g']} z_c={row['z_c']}"
          f"  paper={row['paper']}  agrees={row['agrees']}")

# %% [markdown]
# ## Disagreements with the paper
# The paper's rough-3D value ($z_c = 6$) would need $g = 2$ constraints per rough contact; the
# counting it uses in 2D ($g = d$) gives $f = 6$, $g = 3$, $z_c = 4$ (the isostatic value of
# frictional spheres, $d + 1$).

# %%
bad = paper_disagreements()
for row in bad:
    print("disagreement:", row)

# %%
study.write(
    {"rule": "z_c = 2 f / g", "source": "symbolic.rigidity.coordination_table"},
    {
        "table": table,
        "paper_values": [
            {"dim": k[0], "rough": k[1], "spherical": k[2], "paper": v}
            for k, v in PAPER_VALUES.items()
        ],
        "disagreements": bad,
        "n_cases": len(table),
        "n_stated_by_paper": sum(r["paper"] is not None for r in table),
        "n_agree": sum(r["agrees"] is True for r in table),
    },
)
